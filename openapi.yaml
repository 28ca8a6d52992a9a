openapi: 3.1.0
info:
  title: sunfarm
  version: 0.1.0
  description: |
    Render farm for Sunflow `.sc` scenes. Submit a scene, follow its progress
    (polling or Server-Sent Events), download the EXR/PNG result.

    With `--token` (env `SUNFARM_TOKEN`), every `/v1` route and `/metrics`
    need `Authorization: Bearer <token>` (the scheme name in any case);
    `/healthz`, `/readyz` and `/openapi.yaml` stay open.

    Users and permissions (`--users users.toml`, env `SUNFARM_USERS`; the
    `--token` is one more admin user): `admin` may do everything;
    `submitter` submits and reads, cancels, deletes and re-prioritises its
    own jobs only (another user's job answers 404, as if it did not exist,
    and `GET /v1/jobs` lists only its own); `viewer` reads everything and
    gets 403 on any change; `worker` reaches only `GET /v1/me`. `/metrics`
    is for admins and viewers, `/v1/audit` for admins; any route not listed
    here is admin-only. Every job has an `owner` (null on an open server).
    429 (with `Retry-After`) answers too many submits of one user
    (`--submits-per-minute`), too many failed authentications from one
    address (`--auth-failures-per-minute`, then every request with a token
    from it until the wait is over), and a submit over the user's
    `max_active_jobs`. Quotas over size answer 413 (`max_upload_mb`,
    `max_disk_mb`) or 422 (`max_pixels_per_job`, `max_priority`); the
    message names the quota.

    Browser requests that change state (POST, PATCH, DELETE) whose `Origin`
    is neither this server's own (as named by `Host`) nor listed in
    `--allowed-origins` get 403; requests without `Origin` (curl, scripts,
    `sunfarm submit`) are not affected.

    Connections: request headers must arrive within `--header-timeout-seconds`
    (default 10; idle keep-alive connections close after it too), a request
    body that sends nothing for `--body-idle-timeout-seconds` (default 30)
    is aborted with 408, and at most `--max-connections` (default 512) are
    served at once (more wait). Error messages name files by their path in
    the upload, never by a path on the server.

    Every error has the same body: `{"error":{"code","message","file","line","column"}}`
    (`file`/`line`/`column` are set for scene errors, null otherwise).
servers:
  # Relative: the server that served this document (whatever it listens on).
  - url: /
security:
  - bearer: []
tags:
  - name: jobs
  - name: results
  - name: operations
  - name: workers
  - name: dashboard

paths:
  /v1/jobs:
    post:
      tags: [jobs]
      operationId: submitJob
      summary: Submit a scene
      description: |
        Either the raw `.sc` text as the body (`text/plain` or
        `application/octet-stream`; `name` and `priority` as query
        parameters), or `multipart/form-data` with one `scene` part, any
        number of `asset` parts whose filename is their path relative to the
        scene (textures, includes, meshes, `.hdr` maps), and optional `name`
        and `priority` parts. The scene is parsed, checked and built before
        the job is created.

        Limits (a refused upload leaves nothing on the server): at most
        `--max-upload-mb` in all (413), `--max-upload-parts` parts (default
        4096; 413), asset paths of at most 16 components (400) creating at
        most `--max-upload-folders` folders (default 256; 413); a path that
        is both a file and a folder of another part (`a` and `a/b`) is a 400
        naming both. `name` is at most 256 characters without control
        characters, `priority` an integer 0–100 (422 otherwise; a number
        with no fractional part such as `100.0` counts as an integer). An
        empty scene (no body, or only white space and comments) is a 400
        `bad_scene` saying so, with `line` and `column` null.

        **Sequences** (one scene file per frame, one job): multipart with a
        `scene_pattern` part (`shot.####.sc` or `frames/f_%04d.sc`: one run
        of `#`, or `%d`/`%0Nd`, padding at most 9) and a `frames` part
        (`1-240`, `1-240x2` for every second frame, `1,5,10-20`; frame
        numbers 0–999999999, duplicates merged, rendered in ascending
        order; at most 4096 bytes), every frame file and shared file as
        `asset` parts, and no `scene` part. Every frame is parsed and
        checked at submit: a missing or broken frame is a 400 whose message
        starts `frame N:` and whose `file`/`line`/`column` locate the
        problem (the frame file, or an include it uses); a frame over the
        scene budget is a 422 the same way; more frames than `--max-frames`
        (default 10,000) is a 422, answered before anything is expanded. A
        bad pattern or frame set is a 400. Without `frames` a job is one
        image as before.

        **Tar bodies** (`application/x-tar`, also gzip-compressed, detected
        by its magic; `application/gzip` is accepted as the type): a whole
        folder in one request, e.g. `tar c -C shot . | curl --data-binary @-
        -H 'Content-Type: application/x-tar'
        '…/v1/jobs?scene_pattern=shot.%23%23%23%23.sc&frames=1-240'`. Name
        the scene with the `scene` query parameter (one image) or give
        `scene_pattern` and `frames` (a sequence). Only regular files and
        folders are accepted (a link, device or other entry type is a 400),
        as are clean relative paths (absolute paths and `..` are a 400). The
        limits of multipart uploads apply: `--max-upload-mb` to the body and
        again to the unpacked size (413), `--max-upload-parts` to the
        entries (413), 16 path components (400), `--max-upload-folders`
        (413). A damaged or truncated archive is a 400.

        **Blob references** (content-addressed assets): every file of a job
        is stored once per server by its SHA-256, shared by every job and
        frame that uses it, and removed with the last job using it. A client
        asks `HEAD /v1/blobs/{sha256}` which files the server has, uploads
        the others with `PUT /v1/blobs/{sha256}`, and then sends each file as
        a reference instead of its bytes: a multipart `scene_ref` or
        `asset_ref` part whose filename is the path (as for `scene`/`asset`)
        and whose body is the file's SHA-256 (64 lowercase hex digits), or
        in a tar body an empty regular file whose pax extended header has
        the record `SUNFARM.sha256=<hex>` (a reference entry with data is a
        400). A reference to a blob the server does not have is a 409
        `conflict` naming it (put it, then submit again); a malformed one is
        a 400. References count as parts like files; the blobs they name
        may total at most `--max-upload-mb` (422).
      parameters:
        - name: scene
          in: query
          description: Tar bodies only. The top-level scene's path in the archive.
          schema: { type: string }
        - name: scene_pattern
          in: query
          description: A sequence's frame file pattern (tar bodies, or instead of the multipart part).
          schema: { type: string, maxLength: 1024 }
        - name: frames
          in: query
          description: A sequence's frame set (tar bodies, or instead of the multipart part).
          schema: { type: string, maxLength: 4096 }
        - name: requires
          in: query
          description: |
            Tags a worker needs to render the job (`gpu,linux`; tar bodies, or
            instead of the multipart part): only workers with every one of them
            claim its buckets (`sunfarm worker --tags`). At most 16 tags of at
            most 32 bytes (422), of letters, digits, `-`, `_` and `.` (400).
            While no live worker has them all, the job's `warnings` say
            `waiting for a worker with tags …`.
          schema: { $ref: "#/components/schemas/TagList" }
        - name: notify_url
          in: query
          description: |
            A webhook (or the multipart part of that name): when the job
            completes, fails or is canceled, the Job object is POSTed there
            once (retried up to 5 times with growing pauses on an error or
            non-2xx answer; redirects are not followed), with headers
            `X-Sunfarm-Event` (`job.completed`, …), `X-Sunfarm-Delivery`
            (`ID:STATUS`, the same on every retry) and, with
            `--webhook-secret`, `X-Sunfarm-Signature: sha256=HEX` (HMAC-SHA256
            of the body). `http`/`https` only, no user name or password, at
            most 2048 bytes (400/422); the host must be listed in the server's
            `--webhook-allow-hosts` (422 otherwise, and always 422 when the
            server has none).
          schema: { type: string, maxLength: 2048 }
        - name: name
          in: query
          description: Job name (default the scene's file name); no control characters.
          schema: { $ref: "#/components/schemas/JobName" }
        - name: priority
          in: query
          description: 0–100, higher renders first.
          schema: { type: integer, minimum: 0, maximum: 100, default: 50 }
      requestBody:
        required: true
        content:
          text/plain:
            schema:
              type: string
              minLength: 1
              description: The `.sc` scene text. Text that does not parse is a 400 `bad_scene` with its position.
            example: |
              image {
                resolution 32 24
                aa 0 0
              }
              camera {
                type pinhole
                eye 0 0 -5
                target 0 0 0
                up 0 1 0
                fov 45
                aspect 1.333
              }
              light {
                type point
                color 1 1 1
                power 100
                p 0 3 -3
              }
              shader {
                name grey
                type diffuse
                diff 0.7 0.7 0.7
              }
              object {
                shader grey
                type sphere
                c 0 0 0
                r 1
              }
          application/octet-stream:
            schema: { type: string, format: binary, minLength: 1 }
          application/x-tar:
            schema: { type: string, format: binary }
          application/gzip:
            schema: { type: string, format: binary }
          multipart/form-data:
            schema:
              type: object
              required: [scene]
              properties:
                scene:
                  type: string
                  format: binary
                  description: The top-level `.sc`/`.sca` file.
                asset:
                  type: array
                  items: { type: string, format: binary }
                  description: Files the scene references; filename = path relative to the scene.
                name: { $ref: "#/components/schemas/JobName" }
                priority: { type: integer, minimum: 0, maximum: 100 }
                scene_pattern:
                  type: string
                  maxLength: 1024
                  description: A sequence's frame file pattern (`shot.####.sc`, `f_%04d.sc`); needs `frames`.
                frames:
                  type: string
                  maxLength: 4096
                  description: A sequence's frame set (`1-240`, `1-240x2`, `1,5,10-20`); needs `scene_pattern`.
                scene_ref:
                  type: string
                  pattern: "^\\s*[0-9a-f]{64}\\s*$"
                  description: Instead of `scene`, the SHA-256 of a blob the server has; filename = the scene's name.
                asset_ref:
                  type: array
                  items: { type: string, pattern: "^\\s*[0-9a-f]{64}\\s*$" }
                  description: Instead of an `asset` part, the SHA-256 of a blob the server has; filename = path relative to the scene.
                requires:
                  $ref: "#/components/schemas/TagList"
                notify_url:
                  type: string
                  maxLength: 2048
                  description: A webhook for the final status (see the query parameter).
      responses:
        "201":
          description: Job created (queued).
          headers:
            Location:
              schema: { type: string }
              description: URL of the job.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/Error" }
        "409": { $ref: "#/components/responses/Conflict" }
        "413": { $ref: "#/components/responses/PayloadTooLarge" }
        "415": { $ref: "#/components/responses/Error" }
        "422": { $ref: "#/components/responses/Unprocessable" }
        "503": { $ref: "#/components/responses/Error" }
        "429": { $ref: "#/components/responses/TooManyRequests" }
    get:
      tags: [jobs]
      operationId: listJobs
      summary: List jobs, newest first
      parameters:
        - name: status
          in: query
          schema: { $ref: "#/components/schemas/JobStatus" }
        - name: owner
          in: query
          description: Only this user's jobs (a submitter only ever sees its own); empty means every owner.
          schema:
            type: string
            maxLength: 64
            pattern: "^$|^[A-Za-z0-9._@-]+$"
        - name: limit
          in: query
          schema: { type: integer, minimum: 1, maximum: 500, default: 50 }
        - name: cursor
          in: query
          description: "`next_cursor` of the previous page (a job id); empty means the first page. Anything else is a 400."
          schema:
            type: string
            pattern: "^$|^[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{12}$"
      responses:
        "200":
          description: One page of jobs.
          content:
            application/json:
              schema:
                type: object
                required: [jobs, next_cursor]
                properties:
                  jobs:
                    type: array
                    items: { $ref: "#/components/schemas/Job" }
                  next_cursor:
                    type: [string, "null"]
                    description: Pass as `cursor` for the next (older) page; null on the last page.
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "422": { $ref: "#/components/responses/Unprocessable" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

    delete:
      tags: [jobs]
      operationId: deleteJobs
      summary: Delete finished jobs in bulk
      description: |
        Deletes every job in `status` (completed, failed or canceled) that
        finished before `finished_before` (default: now), with its files.
        Answers how many. Another status is a 422.
      parameters:
        - name: status
          in: query
          required: true
          schema: { type: string, enum: [completed, failed, canceled] }
        - name: finished_before
          in: query
          description: "RFC 3339 time, `Z` or `±HH:MM` (e.g. `2026-01-31T00:00:00Z`); anything else is a 400."
          schema: { type: string, format: date-time }
      responses:
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: How many jobs were deleted.
          content:
            application/json:
              schema:
                type: object
                required: [deleted]
                properties:
                  deleted: { type: integer, minimum: 0 }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "422": { $ref: "#/components/responses/Unprocessable" }

  /v1/jobs/{id}:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      tags: [jobs]
      operationId: getJob
      summary: One job, with bucket render statistics in `stats`
      parameters:
        - name: buckets
          in: query
          description: Add `stats.bucket_renders`, the render count of every bucket (`true` or `false`; anything else is a 400).
          schema: { type: boolean, default: false }
      responses:
        "200":
          description: The job.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }
    patch:
      tags: [jobs]
      operationId: updateJob
      summary: Change the priority of a queued or rendering job
      requestBody:
        required: true
        content:
          application/json:
            schema:
              type: object
              additionalProperties: false
              required: [priority]
              properties:
                priority:
                  type: integer
                  minimum: 0
                  maximum: 100
                  description: A JSON number with no fractional part (`100` or `100.0`).
      responses:
        "200":
          description: The job with its new priority.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "422": { $ref: "#/components/responses/Unprocessable" }
        "429": { $ref: "#/components/responses/TooManyRequests" }
    delete:
      tags: [jobs]
      operationId: deleteJob
      summary: Delete a job and its files (a rendering job is canceled first)
      responses:
        "204": { description: Deleted. }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { $ref: "#/components/responses/NotFound" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/jobs/{id}/cancel:
    parameters:
      - $ref: "#/components/parameters/JobId"
    post:
      tags: [jobs]
      operationId: cancelJob
      summary: Cancel a queued or rendering job (no further bucket starts)
      responses:
        "200":
          description: The canceled job (also when it was already canceled).
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/jobs/check:
    post:
      tags: [jobs]
      operationId: checkJob
      summary: Dry run of a submission (creates nothing)
      description: |
        Takes exactly what `POST /v1/jobs` takes (raw scene, multipart,
        tar bodies, sequences, the same query parameters and limits) and
        runs the same checks, then answers 200 with what the job would be,
        or the same 400/413/415/422 errors. No job is created and the
        upload is removed before the answer.
      parameters:
        - name: scene
          in: query
          description: Tar bodies only. The top-level scene's path in the archive.
          schema: { type: string }
        - name: scene_pattern
          in: query
          schema: { type: string, maxLength: 1024 }
        - name: frames
          in: query
          schema: { type: string, maxLength: 4096 }
        - name: name
          in: query
          schema: { $ref: "#/components/schemas/JobName" }
        - name: priority
          in: query
          schema: { type: integer, minimum: 0, maximum: 100, default: 50 }
      requestBody:
        required: true
        content:
          text/plain:
            schema: { type: string, minLength: 1, description: The `.sc` scene text. }
          application/octet-stream:
            schema: { type: string, format: binary, minLength: 1 }
          application/x-tar:
            schema: { type: string, format: binary }
          application/gzip:
            schema: { type: string, format: binary }
          multipart/form-data:
            schema:
              type: object
              description: The parts of `POST /v1/jobs`.
              properties:
                scene: { type: string, format: binary }
                asset:
                  type: array
                  items: { type: string, format: binary }
                name: { $ref: "#/components/schemas/JobName" }
                priority: { type: integer, minimum: 0, maximum: 100 }
                scene_pattern: { type: string, maxLength: 1024 }
                frames: { type: string, maxLength: 4096 }
      responses:
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: The submission passes; what the job would be.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/DryRun" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/Error" }
        "413": { $ref: "#/components/responses/PayloadTooLarge" }
        "415": { $ref: "#/components/responses/Error" }
        "422": { $ref: "#/components/responses/Unprocessable" }
        "503": { $ref: "#/components/responses/Error" }

  /v1/jobs/{id}/pause:
    parameters:
      - $ref: "#/components/parameters/JobId"
    post:
      tags: [jobs]
      operationId: pauseJob
      summary: Pause a queued or rendering job
      description: |
        No new bucket of the job starts; buckets rendering at that moment
        finish and are kept. Status `paused`, which survives restarts. A
        paused job can be resumed, canceled, deleted or given another
        priority. Pausing a paused job answers it unchanged.
      responses:
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: The paused job.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }

  /v1/jobs/{id}/resume:
    parameters:
      - $ref: "#/components/parameters/JobId"
    post:
      tags: [jobs]
      operationId: resumeJob
      summary: Resume a paused job
      description: "Back to `rendering` (or `queued` when no bucket of it is done yet). 409 unless paused."
      responses:
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: The resumed job.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }

  /v1/jobs/{id}/requeue:
    parameters:
      - $ref: "#/components/parameters/JobId"
    post:
      tags: [jobs]
      operationId: requeueJob
      summary: Render a failed or canceled job again
      description: |
        Renders only the buckets that are not done (finished buckets and
        their tiles are kept), with their failure counts reset; the job's
        error and finish time are cleared and `attempts` goes up by one.
        With `all=true` every bucket renders again. The job keeps its id.
        409 unless the job is failed or canceled.
      parameters:
        - name: all
          in: query
          description: Render every bucket again (`true` or `false`; anything else is a 400).
          schema: { type: boolean, default: false }
      responses:
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: The requeued job (`queued`, or `rendering` when buckets of it are kept).
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Job" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }

  /v1/jobs/{id}/buckets:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      tags: [jobs]
      operationId: jobBuckets
      summary: The bucket timeline of a job
      description: |
        Every bucket (of every frame) in bucket order: its rectangle,
        status, the worker that claimed it last (for a done bucket: the one
        that stored its tile), start and end time, render time, rays,
        claims, stored renders and failed renders. At most `limit`
        (default and most 10,000) per page; `next_cursor` gets the next.
      parameters:
        - name: frame
          in: query
          description: Only the buckets of this frame (sequences).
          schema: { type: integer }
        - name: cursor
          in: query
          description: "`next_cursor` of the previous page: buckets after this index."
          schema: { type: integer, minimum: -1 }
        - name: limit
          in: query
          schema: { type: integer, minimum: 1, maximum: 10000, default: 10000 }
      responses:
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: One page of the timeline.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/BucketTimeline" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "422": { $ref: "#/components/responses/Unprocessable" }

  /v1/jobs/{id}/events:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      tags: [jobs]
      operationId: jobEvents
      summary: Server-Sent Events for one job, resumable with Last-Event-ID
      description: |
        Every event has an `id:` (from the same sequence as `GET /v1/events`;
        the ids of one job's stream grow, with gaps). Opens with a `status`
        event (data: the Job object). Then one `bucket` event per stored
        bucket (data: BucketEvent) and one `status` event per state change;
        a sequence's bucket events carry their `frame`, and each assembled
        frame sends a `frame` event (data: FrameEvent). Status events and
        bucket events carry the job's `eta_seconds` (bucket events the latest
        estimate, refreshed at most once a second). Ends after a final status
        (`completed`, `failed`, `canceled`), or with a `deleted` event.
        Comment lines keep the connection alive. Works with `curl -N`.

        Reconnecting with `Last-Event-ID` replays this job's events after
        that id, from the last 16384 job events this server kept (of all
        jobs together), and goes on live. When that cannot be done (the id
        is older than that, from another API replica or from before a
        restart, or events were lost) a `resync` event (data: the Job as it
        is now) comes instead: reload what was drawn from bucket events. If
        the job ended or went while its events were lost, the stream ends
        with a `status` or `deleted` event without an id.
      parameters:
        - name: Last-Event-ID
          in: header
          description: The id of the last event received.
          schema: { type: string }
      responses:
        "200":
          description: The event stream.
          content:
            text/event-stream:
              # One event of the stream (the `id:`, `event:` and `data:` lines).
              schema:
                type: object
                required: [event, data]
                properties:
                  id: { type: string, pattern: "^[0-9]+$" }
                  event:
                    type: string
                    enum: [status, resync, bucket, frame, deleted]
                  data:
                    type: string
                    contentMediaType: application/json
                    description: "JSON: a Job (`status`, `resync`), a BucketEvent (`bucket`), a FrameEvent (`frame`) or `{\"id\"}` (`deleted`)."
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/jobs/{id}/image.exr:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      tags: [results]
      operationId: jobImageExr
      summary: The final image as OpenEXR (32-bit float RGBA, linear, premultiplied)
      parameters:
        - $ref: "#/components/parameters/Range"
      responses:
        "200":
          description: "The image (`Accept-Ranges: bytes`; HEAD gives the headers only)."
          content:
            image/x-exr:
              schema: { type: string, format: binary }
        "206":
          description: The requested range (`Content-Range` says which).
          headers:
            Content-Range:
              schema: { type: string }
          content:
            image/x-exr:
              schema: { type: string, format: binary }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "416": { $ref: "#/components/responses/RangeNotSatisfiable" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/jobs/{id}/image.png:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      tags: [results]
      operationId: jobImagePng
      summary: The final image as 8-bit sRGB PNG with alpha
      parameters:
        - $ref: "#/components/parameters/Range"
      responses:
        "200":
          description: "The image (`Accept-Ranges: bytes`; HEAD gives the headers only)."
          content:
            image/png:
              schema: { type: string, format: binary }
        "206":
          description: The requested range (`Content-Range` says which).
          headers:
            Content-Range:
              schema: { type: string }
          content:
            image/png:
              schema: { type: string, format: binary }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "416": { $ref: "#/components/responses/RangeNotSatisfiable" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/jobs/{id}/frames:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      tags: [results]
      operationId: listFrames
      summary: The frames of a sequence job, in frame order, in pages
      description: 409 for a one-image job.
      parameters:
        - name: limit
          in: query
          schema: { type: integer, minimum: 1, maximum: 1000, default: 100 }
        - name: cursor
          in: query
          description: Position of the page's first frame (0-based); `next_cursor` of the previous page.
          schema: { type: integer, minimum: 0, maximum: 9223372036854775807, default: 0 }
      responses:
        "200":
          description: One page of frames.
          content:
            application/json:
              schema:
                type: object
                required: [frames, next_cursor]
                properties:
                  frames:
                    type: array
                    items: { $ref: "#/components/schemas/Frame" }
                  next_cursor: { type: [integer, "null"] }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "422": { $ref: "#/components/responses/Unprocessable" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/jobs/{id}/images.tar:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      tags: [results]
      operationId: sequenceImagesTar
      summary: Every finished frame of a sequence in one tar stream
      description: |
        An uncompressed ustar archive, streamed (never built in memory),
        with one entry per done frame in frame order, named by the pattern
        without its folders (`shot.0001.exr` for `shot.####.sc`; a name
        over 100 bytes becomes `000000001.exr`). Frames not done yet are
        left out; `X-Frames-Included` gives the count. 409 for a one-image
        job.
      parameters:
        - name: format
          in: query
          schema: { type: string, enum: [exr, png], default: exr }
      responses:
        "200":
          description: The archive.
          headers:
            X-Frames-Included:
              schema: { type: integer }
          content:
            application/x-tar:
              schema: { type: string, format: binary }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/jobs/{id}/frames/{n}:
    parameters:
      - $ref: "#/components/parameters/JobId"
      - $ref: "#/components/parameters/FrameNumber"
    get:
      tags: [results]
      operationId: getFrame
      summary: One frame of a sequence job
      responses:
        "200":
          description: The frame.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Frame" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/jobs/{id}/frames/{n}/image.exr:
    parameters:
      - $ref: "#/components/parameters/JobId"
      - $ref: "#/components/parameters/FrameNumber"
    get:
      tags: [results]
      operationId: frameImageExr
      summary: "A frame's image as OpenEXR (as `image.exr`); 409 until the frame is done"
      description: |
        `Content-Disposition` names the file by the pattern (`shot.0007.exr`
        for `shot.####.sc`, without the pattern's folders). Ranges as for
        the job's images.
      parameters:
        - $ref: "#/components/parameters/Range"
      responses:
        "200":
          description: The image.
          content:
            image/x-exr:
              schema: { type: string, format: binary }
        "206":
          description: The requested range (`Content-Range` says which).
          headers:
            Content-Range:
              schema: { type: string }
          content:
            image/x-exr:
              schema: { type: string, format: binary }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "416": { $ref: "#/components/responses/RangeNotSatisfiable" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/jobs/{id}/frames/{n}/image.png:
    parameters:
      - $ref: "#/components/parameters/JobId"
      - $ref: "#/components/parameters/FrameNumber"
    get:
      tags: [results]
      operationId: frameImagePng
      summary: "A frame's image as PNG (as `image.png`); 409 until the frame is done"
      description: |
        `Content-Disposition` names the file by the pattern (`shot.0007.exr`
        for `shot.####.sc`, without the pattern's folders). Ranges as for
        the job's images.
      parameters:
        - $ref: "#/components/parameters/Range"
      responses:
        "200":
          description: The image.
          content:
            image/png:
              schema: { type: string, format: binary }
        "206":
          description: The requested range (`Content-Range` says which).
          headers:
            Content-Range:
              schema: { type: string }
          content:
            image/png:
              schema: { type: string, format: binary }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "416": { $ref: "#/components/responses/RangeNotSatisfiable" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/jobs/{id}/frames/{n}/preview.png:
    parameters:
      - $ref: "#/components/parameters/JobId"
      - $ref: "#/components/parameters/FrameNumber"
    get:
      tags: [results]
      operationId: framePreviewPng
      summary: "A frame's PNG once it is done (409 before); the download name ends `-preview.png`"
      description: |
        `Content-Disposition` names the file by the pattern (`shot.0007.exr`
        for `shot.####.sc`, without the pattern's folders). Ranges as for
        the job's images.
      parameters:
        - $ref: "#/components/parameters/Range"
      responses:
        "200":
          description: The image.
          content:
            image/png:
              schema: { type: string, format: binary }
        "206":
          description: The requested range (`Content-Range` says which).
          headers:
            Content-Range:
              schema: { type: string }
          content:
            image/png:
              schema: { type: string, format: binary }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }
        "416": { $ref: "#/components/responses/RangeNotSatisfiable" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/jobs/{id}/preview.png:
    parameters:
      - $ref: "#/components/parameters/JobId"
    get:
      tags: [results]
      operationId: jobPreviewPng
      summary: The image so far (unrendered buckets transparent), in any state
      description: |
        Made from the finished buckets, downscaled by a whole factor (box
        filter) to at most 1024 pixels on the long side unless `full=true`.
        Made at most once per newly finished bucket (cached per job;
        concurrent requests share one computation). HEAD answers the headers
        (with `X-Preview-Size`) without making the image.
      parameters:
        - name: full
          in: query
          description: Full size instead of at most 1024 pixels on the long side (`true` or `false`; anything else is a 400).
          schema: { type: boolean, default: false }
      responses:
        "200":
          description: The partial image.
          headers:
            X-Preview-Size:
              schema: { type: string }
              description: "`WIDTHxHEIGHT` of the preview."
          content:
            image/png:
              schema: { type: string, format: binary }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "404": { $ref: "#/components/responses/NotFound" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/me:
    get:
      tags: [operations]
      operationId: getMe
      summary: The caller's user, role, quotas and usage
      responses:
        "200":
          description: Who the token belongs to.
          content:
            application/json:
              schema:
                type: object
                required: [user, role, quotas, usage]
                properties:
                  user: { type: [string, "null"], description: Null on an open server. }
                  role: { type: string, enum: [admin, submitter, viewer, worker] }
                  quotas: { $ref: "#/components/schemas/Quotas" }
                  usage:
                    type: [object, "null"]
                    description: Null on an open server.
                    required: [active_jobs, jobs, disk_mb]
                    properties:
                      active_jobs: { type: integer }
                      jobs: { type: integer }
                      disk_mb:
                        type: integer
                        description: Job folders and the jobs' database rows, in MiB (rounded up).
        "401": { $ref: "#/components/responses/Unauthorized" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/audit:
    get:
      tags: [operations]
      operationId: listAudit
      summary: Audit log of state-changing requests, newest first (admins)
      parameters:
        - name: actor
          in: query
          schema: { type: string }
        - name: job
          in: query
          schema: { type: string }
        - name: limit
          in: query
          schema: { type: integer, minimum: 1, maximum: 1000, default: 100 }
        - name: cursor
          in: query
          description: "`next_cursor` of the previous page; empty means the first page."
          schema:
            type: string
            pattern: "^$|^[0-9a-fA-F]{8}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{4}-[0-9a-fA-F]{12}$"
      responses:
        "200":
          description: One page of entries.
          content:
            application/json:
              schema:
                type: object
                required: [entries, next_cursor]
                properties:
                  entries:
                    type: array
                    items: { $ref: "#/components/schemas/AuditEntry" }
                  next_cursor: { type: [string, "null"] }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "422": { $ref: "#/components/responses/Unprocessable" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /v1/blobs/{sha256}:
    parameters:
      - name: sha256
        in: path
        required: true
        description: The blob's SHA-256, 64 lowercase hex digits (anything else is a 400).
        schema: { type: string, pattern: "^[0-9a-f]{64}$" }
    head:
      tags: [jobs]
      operationId: headBlob
      summary: Whether the server has a blob
      description: |
        200 (with the blob's size as `Content-Length`) when the server has
        the file with this SHA-256, from an upload or any job's files; 404
        otherwise. Lets a client send only the files the server lacks.
      responses:
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: The server has the blob.
          headers:
            Content-Length:
              schema: { type: integer }
              description: The blob's size in bytes.
        "400": { description: Not a SHA-256. }
        "401": { description: Missing or wrong bearer token. }
        "404": { description: No such blob. }
    put:
      tags: [jobs]
      operationId: putBlob
      summary: Upload a blob
      description: |
        Stores the body as the blob named by its SHA-256, for submissions
        to name by reference (`scene_ref`/`asset_ref` parts). The body is
        hashed as it streams and kept only when its SHA-256 is the one in
        the path (400 otherwise, nothing kept); at most `--max-upload-mb`
        (413). When the server already has the blob the answer is 200 and
        the body is not needed. Blobs uploaded but not used by any job may
        total at most 4 × `--max-upload-mb` (413 beyond) and are removed
        an hour after their last upload; a blob used by jobs is removed
        with the last of them.
      requestBody:
        required: true
        content:
          application/octet-stream:
            schema: { type: string, format: binary }
      responses:
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: The server already had the blob.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Blob" }
        "201":
          description: Stored.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Blob" }
        "400": { $ref: "#/components/responses/BadRequest" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "408": { $ref: "#/components/responses/Error" }
        "413": { $ref: "#/components/responses/PayloadTooLarge" }
  /v1/workers:
    get:
      tags: [workers]
      operationId: listWorkers
      summary: Every render process of the farm
      description: |
        The in-process render pool of each `sunfarm serve` with threads and
        every `sunfarm worker`, by name, from the registry in the database
        (every API replica lists the same). Each registers at start and
        heartbeats every third of its lease time; one silent for its whole
        lease time (or stopped) is `offline`. `buckets_per_second` and
        `rays_per_second` cover the minute before its last heartbeat.
      responses:
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: The workers.
          content:
            application/json:
              schema:
                type: object
                required: [workers]
                properties:
                  workers:
                    type: array
                    items: { $ref: "#/components/schemas/Worker" }
        "401": { $ref: "#/components/responses/Unauthorized" }

  /v1/workers/{id}:
    parameters:
      - $ref: "#/components/parameters/WorkerId"
    delete:
      tags: [workers]
      operationId: forgetWorker
      summary: Forget an offline worker (409 while it is not offline)
      responses:
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "204": { description: Forgotten. }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }

  /v1/workers/{id}/drain:
    parameters:
      - $ref: "#/components/parameters/WorkerId"
    post:
      tags: [workers]
      operationId: drainWorker
      summary: Let a worker finish its buckets and take no more
      description: |
        The worker stores the buckets it holds (none is given back or lost)
        and claims no more; status `draining`. A `sunfarm worker` then
        exits (and shows `offline`); a server's in-process pool stays idle
        until `undrain`. Takes effect at once where events reach the worker,
        at its next heartbeat (a third of its lease time) otherwise. 409 for
        an offline worker.
      responses:
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: The worker.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Worker" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }

  /v1/workers/{id}/undrain:
    parameters:
      - $ref: "#/components/parameters/WorkerId"
    post:
      tags: [workers]
      operationId: undrainWorker
      summary: Let a draining worker take buckets again
      responses:
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: The worker.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Worker" }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "404": { $ref: "#/components/responses/NotFound" }
        "409": { $ref: "#/components/responses/Conflict" }

  /v1/events:
    get:
      tags: [operations]
      operationId: farmEvents
      summary: Server-Sent Events for the whole farm, resumable with Last-Event-ID
      description: |
        Every event has an `id:`. A new stream opens with a `ready` event
        (data `{}`) carrying the latest id. Then `job_created` and
        `job_status` (data: the Job, with its `eta_seconds`), `job_progress`
        (data: `{id, buckets_done, buckets_total, progress, eta_seconds}`, at
        most one a second per job, the latest one sent when the second is
        over), `job_deleted`
        (data `{id}`), and `worker_online`, `worker_offline`,
        `worker_status` (data: the Worker; the registry is compared every
        second).

        Reconnecting with `Last-Event-ID` (browsers' `EventSource` does it
        by itself) replays the events after that id, from the last 2048
        this server kept. When that cannot be done (the id is older than
        that, from another API replica or from before a restart, or the
        client read too slowly) a `resync` event comes instead, with the id
        to follow from: reload what you show. Ends at shutdown; comment
        lines keep the connection alive.
      parameters:
        - name: Last-Event-ID
          in: header
          description: The id of the last event received.
          schema: { type: string }
      responses:
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: The event stream.
          content:
            text/event-stream:
              schema:
                type: object
                required: [id, event, data]
                properties:
                  id: { type: string, pattern: "^[0-9]+$" }
                  event:
                    type: string
                    enum: [ready, resync, job_created, job_status, job_progress, job_deleted,
                           worker_online, worker_offline, worker_status]
                  data:
                    type: string
                    contentMediaType: application/json
        "401": { $ref: "#/components/responses/Unauthorized" }

  /v1/farm:
    get:
      tags: [operations]
      operationId: farmSummary
      summary: The farm at a glance
      responses:
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }
        "200":
          description: The summary.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/FarmSummary" }
        "401": { $ref: "#/components/responses/Unauthorized" }

  /healthz:
    get:
      tags: [operations]
      operationId: healthz
      summary: Liveness (no auth, no database)
      security: []
      responses:
        "200":
          description: The process is up.
          content:
            application/json:
              schema:
                type: object
                properties:
                  status: { type: string, const: ok }

  /readyz:
    get:
      tags: [operations]
      operationId: readyz
      summary: Readiness (database reachable, data folder and database writable, not shutting down)
      description: |
        503 with the reason while the farm is degraded: the periodic probe
        cannot write under the data folder or to the database, or storing
        buckets keeps failing with a transient fault (disk full, too many open
        files, database busy or full). Rendering waits meanwhile; no job fails
        for it.
      security: []
      responses:
        "200":
          description: Ready.
          content:
            application/json:
              schema:
                type: object
                properties:
                  status: { type: string, const: ready }
        "503": { $ref: "#/components/responses/Error" }

  /metrics:
    get:
      tags: [operations]
      operationId: metrics
      summary: Prometheus metrics (classic text format, or OpenMetrics on request)
      description: |
        The classic Prometheus text format (`text/plain; version=0.0.4`) by
        default; OpenMetrics 1.0 when `Accept` lists
        `application/openmetrics-text` at a quality at least that of
        `text/plain` (what Prometheus sends). Series: `sunfarm_jobs{status}`,
        `sunfarm_queue_depth`, `sunfarm_buckets_leased` (rendering now plus
        leased ahead, up to `sunfarm_render_threads` × 1.25),
        `sunfarm_render_threads`, `sunfarm_buckets_rendered_total`,
        `sunfarm_bucket_failures_total`, `sunfarm_rays_total`,
        `sunfarm_workers{status}` (idle, rendering, draining, offline),
        `sunfarm_render_seconds_total`, `sunfarm_submissions_checking`,
        `sunfarm_submissions_abandoned_total`,
        `sunfarm_blob_bytes_received_total` (file content received by
        `PUT /v1/blobs` and in submissions; references add nothing).
      responses:
        "200":
          description: Metrics.
          headers:
            Vary:
              schema: { type: string, const: Accept }
          content:
            text/plain:
              schema: { type: string }
            application/openmetrics-text:
              schema: { type: string }
        "401": { $ref: "#/components/responses/Unauthorized" }
        "403": { $ref: "#/components/responses/Forbidden" }
        "429": { $ref: "#/components/responses/TooManyRequests" }

  /openapi.yaml:
    get:
      tags: [operations]
      operationId: openapi
      summary: This document
      security: []
      responses:
        "200":
          description: The OpenAPI document.
          content:
            application/yaml:
              schema: { type: string }

  /:
    get:
      tags: [dashboard]
      operationId: dashboard
      summary: The browser dashboard
      description: |
        One HTML page (job list, job page with live preview, upload form).
        It calls the `/v1` API with `fetch`; with `--token` the page asks for
        the token once and sends it as `Authorization: Bearer`. No auth
        needed for the page itself.
      security: []
      responses:
        "200":
          description: The dashboard page.
          content:
            text/html:
              schema: { type: string }

  /dashboard/{file}:
    get:
      tags: [dashboard]
      operationId: dashboardAsset
      summary: The dashboard's script and style sheet
      security: []
      parameters:
        - name: file
          in: path
          required: true
          schema: { type: string, enum: [app.js, frames.js, control.js, app.css] }
      responses:
        "200":
          description: The file.
          content:
            text/javascript:
              schema: { type: string }
            text/css:
              schema: { type: string }
        "404":
          description: No such file.
          content:
            application/json:
              schema: { $ref: "#/components/schemas/Error" }

components:
  securitySchemes:
    bearer:
      type: http
      scheme: bearer

  parameters:
    WorkerId:
      name: id
      in: path
      required: true
      description: The worker's `id` (`worker:NAME` or `serve:NAME`).
      schema: { type: string }
    JobId:
      name: id
      in: path
      required: true
      schema: { type: string }
    FrameNumber:
      name: n
      in: path
      required: true
      description: A frame number of the sequence (digits only, at most nine).
      schema: { type: integer, minimum: 0, maximum: 999999999 }
    Range:
      name: Range
      in: header
      description: "One byte range (`bytes=0-99`, `bytes=100-`, `bytes=-100`); several ranges get the whole file."
      schema: { type: string }

  responses:
    Error:
      description: Error.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    BadRequest:
      description: Malformed request, or a scene that does not parse/build (`code` bad_scene, with file/line/column).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    Unauthorized:
      description: Missing or wrong bearer token.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    NotFound:
      description: No such job (also another user's job, for a submitter).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    Forbidden:
      description: The caller's role may not do this (e.g. a viewer changing a job), or a browser request from an origin that is neither this server nor in `--allowed-origins`.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    RangeNotSatisfiable:
      description: "The range lies outside the file (`Content-Range: bytes */LENGTH`)."
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    Conflict:
      description: The job is not in a state that allows this (e.g. image of an unfinished job).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    PayloadTooLarge:
      description: Upload larger than `--max-upload-mb`, or with more parts or folders than allowed.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    TooManyRequests:
      description: |
        Over a rate limit (submits per user, failed authentications per
        address) or the `max_active_jobs` quota; try again after
        `Retry-After` seconds.
      headers:
        Retry-After:
          schema: { type: integer, minimum: 1 }
          description: Seconds to wait.
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }
    Unprocessable:
      description: Over the pixel/sample limits (`over_limits`), or a value out of range (`invalid`).
      content:
        application/json:
          schema: { $ref: "#/components/schemas/Error" }

  schemas:
    Quotas:
      type: object
      description: Absent fields are unlimited (the server-wide limits still apply).
      properties:
        max_active_jobs: { type: integer, minimum: 0, description: Jobs queued, rendering or paused at once. }
        max_pixels_per_job: { type: integer, minimum: 0, description: Pixels of one image (each frame of a sequence). }
        max_upload_mb: { type: integer, minimum: 0 }
        max_disk_mb: { type: integer, minimum: 0, description: Disk used by all of the user's jobs. }
        max_priority: { type: integer, minimum: 0, maximum: 100 }

    AuditEntry:
      type: object
      required: [id, at, actor, role, action, method, path, job_id, status, client, detail]
      properties:
        id: { type: string, description: UUIDv7 (sorts by time). }
        at: { type: string, format: date-time }
        actor: { type: [string, "null"], description: The user; null on an open server and for reloads. }
        role: { type: [string, "null"] }
        action: { type: string, description: "submit, cancel, delete, priority, users.reload, or the route's last segment (pause, drain, ...)." }
        method: { type: string }
        path: { type: string, description: "The route, e.g. /v1/jobs/{id}/cancel." }
        job_id: { type: [string, "null"] }
        status: { type: integer, description: HTTP status of the answer. }
        client: { type: [string, "null"], description: Client address. }
        detail: { type: [string, "null"] }

    JobName:
      type: string
      maxLength: 256
      # No control characters (C0, DEL, C1).
      pattern: "^[^\\x00-\\x1f\\x7f-\\x9f]*$"

    TagList:
      type: string
      maxLength: 544
      description: Comma-separated tags, each of letters, digits, `-`, `_` and `.` (at most 16, 32 bytes each).
      example: gpu,linux

    Worker:
      type: object
      required: [id, name, kind, threads, tags, status, draining, started_at, last_seen,
                 stopped_at, current_buckets, buckets_rendered, buckets_per_second,
                 rays_per_second]
      properties:
        id: { type: string, description: "Its lease owner id: `worker:NAME` or `serve:NAME`." }
        name: { type: string, description: "`--name`, default the host name (with PostgreSQL plus the process id)." }
        kind: { type: string, enum: [serve, worker] }
        threads: { type: integer }
        tags: { type: array, items: { type: string } }
        status: { type: string, enum: [idle, rendering, draining, offline] }
        draining: { type: boolean }
        started_at: { type: string, format: date-time }
        last_seen: { type: string, format: date-time, description: Its last heartbeat. }
        stopped_at: { type: [string, "null"], format: date-time }
        current_buckets:
          type: array
          description: The buckets it holds leases of (rendering, or leased ahead).
          items:
            type: object
            required: [job_id, frame, bucket]
            properties:
              job_id: { type: string }
              frame: { type: [integer, "null"], description: "Sequences only." }
              bucket: { type: integer }
        buckets_rendered: { type: integer, description: Buckets it stored since it started. }
        buckets_per_second: { type: number, description: Over the minute before its last heartbeat; 0 when offline. }
        rays_per_second: { type: number }

    FarmSummary:
      type: object
      required: [queue_depth, jobs, workers, buckets_per_second, rays_per_second, disk]
      properties:
        queue_depth: { type: integer, description: Buckets waiting to be rendered in queued or rendering jobs. }
        jobs:
          type: object
          description: Jobs by status (every status, 0 if none).
          additionalProperties: { type: integer }
        workers:
          type: object
          description: Workers by status (idle, rendering, draining, offline).
          additionalProperties: { type: integer }
        buckets_per_second: { type: number, description: Summed over live workers, over the last minute. }
        rays_per_second: { type: number }
        disk:
          type: object
          required: [jobs_bytes, blobs_bytes, complete]
          properties:
            blobs_bytes:
              type: integer
              description: |
                Bytes of the stored blobs, each uploaded file once however
                many jobs share it (with SQLite a job's files are hard links
                to them, so `jobs_bytes` counts them again per job).
            jobs_bytes:
              type: integer
              description: |
                Bytes of job files (scenes, tiles, images): under the data
                folder with SQLite, in the database with PostgreSQL. Measured
                at most every 10 seconds.
            complete: { type: boolean, description: "False: the walk stopped at a million entries (a lower bound)." }

    JobStatus:
      type: string
      enum: [queued, rendering, paused, completed, failed, canceled]

    Error:
      type: object
      required: [error]
      properties:
        error:
          type: object
          required: [code, message, file, line, column]
          properties:
            code:
              type: string
              enum: [bad_scene, bad_request, unauthorized, forbidden, not_found, no_route,
                     method_not_allowed, request_timeout, conflict, payload_too_large,
                     unsupported_media_type, range_not_satisfiable, over_limits, invalid,
                     unavailable, internal, too_many_requests]
            message: { type: string }
            file: { type: [string, "null"], description: Scene file (relative to the scene) of a scene error. }
            line: { type: [integer, "null"] }
            column: { type: [integer, "null"] }

    Warning:
      type: object
      description: |
        A parser warning names file, line and column. A renderer warning
        (found when a render process builds the scene, so it joins the job
        once rendering starts) is about the scene as a whole: it names the
        scene file and has no line or column.
      required: [file, message]
      properties:
        file: { type: string }
        line: { type: integer }
        column: { type: integer }
        message: { type: string }

    Job:
      type: object
      required: [id, name, status, priority, width, height, buckets_done, buckets_total,
                 progress, created_at, started_at, finished_at, error, warnings, stats, links]
      properties:
        id: { type: string, description: UUIDv7 (sorts by creation time). }
        name: { type: string }
        owner:
          type: [string, "null"]
          description: The user who submitted it (users file or `--token`'s `admin`); null on an open server.
        status: { $ref: "#/components/schemas/JobStatus" }
        priority: { type: integer, minimum: 0, maximum: 100 }
        width: { type: integer }
        height: { type: integer }
        buckets_done: { type: integer }
        buckets_total: { type: integer }
        progress: { type: number, minimum: 0, maximum: 1 }
        created_at: { type: string, format: date-time }
        started_at: { type: [string, "null"], format: date-time }
        finished_at: { type: [string, "null"], format: date-time }
        error: { type: [string, "null"] }
        warnings:
          type: array
          items: { $ref: "#/components/schemas/Warning" }
        stats:
          type: object
          required: [rays, render_seconds, wall_seconds]
          properties:
            rays: { type: integer }
            render_seconds: { type: number, description: Thread-seconds spent rendering stored buckets. }
            wall_seconds: { type: [number, "null"] }
            bucket_renders_min:
              type: integer
              description: |
                Only in `GET /v1/jobs/{id}`. Fewest times any bucket's tile was
                rendered and stored; with `bucket_renders_max` 1 for a finished
                job whose buckets were each rendered once (also across crashes
                and restarts).
            bucket_renders_max:
              type: integer
              description: Only in `GET /v1/jobs/{id}`. Most times any bucket was rendered and stored.
            bucket_renders_total:
              type: integer
              description: Only in `GET /v1/jobs/{id}`. Renders stored over all buckets.
            bucket_failures:
              type: integer
              description: Only in `GET /v1/jobs/{id}`. Failed renders that were retried.
            bucket_renders:
              type: array
              items: { type: integer }
              description: Only with `GET /v1/jobs/{id}?buckets=true`. The render count of every bucket, in bucket order.
        links:
          type: object
          properties:
            self: { type: string }
            events: { type: string }
            image_exr: { type: string }
            image_png: { type: string }
            preview_png: { type: string }
            frames: { type: string, description: "Sequences only: the frame list." }
        attempts:
          type: integer
          minimum: 1
          description: 1, plus one per requeue (the job keeps its id and history).
        eta_seconds:
          type: [number, "null"]
          minimum: 0
          description: |
            While rendering: estimated seconds until the last bucket is done
            (the mean measured cost of the done buckets times the buckets
            left, over the live throughput of the last minute, paused time
            left out; see the README). Null otherwise, and before a bucket
            finished.
        requires:
          type: array
          items: { type: string }
          description: Tags a worker needs to render the job (empty - any worker).
        notify_url:
          type: string
          description: The job's webhook (absent without one).
        frames:
          type: object
          description: |
            Sequences only (absent for a one-image job). `buckets_done`,
            `buckets_total` and `progress` of the job cover every frame; the
            job's `image.*` and `preview.png` answer 409 pointing to the
            frames; `width`/`height` are the first frame's.
          required: [pattern, spec, count, done]
          properties:
            pattern: { type: string, description: "The `scene_pattern` as submitted." }
            spec: { type: string, description: "The `frames` set as submitted." }
            count: { type: integer }
            done: { type: integer, description: Frames whose images are assembled. }

    Blob:
      type: object
      required: [sha256, size]
      properties:
        sha256: { type: string, pattern: "^[0-9a-f]{64}$" }
        size: { type: integer, minimum: 0 }
    DryRun:
      type: object
      required: [name, priority, scene_file, width, height, buckets_total, warnings, estimate]
      properties:
        name: { type: string, description: The name the job would get. }
        priority: { type: integer, minimum: 0, maximum: 100 }
        scene_file: { type: string, description: "The scene file (a sequence: its first frame's)." }
        width: { type: integer }
        height: { type: integer }
        buckets_total: { type: integer, description: Buckets of all frames together. }
        frames:
          type: object
          description: Sequences only.
          required: [pattern, spec, count, first, last]
          properties:
            pattern: { type: string }
            spec: { type: string }
            count: { type: integer }
            first: { type: integer }
            last: { type: integer }
        warnings:
          type: array
          items: { $ref: "#/components/schemas/Warning" }
        estimate:
          type: object
          description: "The scene budget's resource estimate (`sunfarm check` prints the same); a sequence: of the frame that needs the most memory."
          required: [memory_bytes, rays_per_pixel, build_rays, largest_texture_texels, triangles, items]
          properties:
            memory_bytes: { type: integer }
            rays_per_pixel: { type: integer }
            build_rays: { type: integer }
            largest_texture_texels: { type: integer }
            triangles: { type: integer }
            items:
              type: array
              description: The biggest contributors, largest first.
              items: { type: object }

    BucketTimeline:
      type: object
      required: [job_id, buckets_total, buckets, next_cursor]
      properties:
        job_id: { type: string }
        buckets_total: { type: integer }
        next_cursor: { type: [integer, "null"], description: Pass as `cursor` for the next page; null on the last page. }
        buckets:
          type: array
          items:
            type: object
            required: [index, x, y, w, h, status, worker, started_at, finished_at, render_ms,
                       rays, attempts, renders, failures]
            properties:
              index: { type: integer, description: Position in the job's bucket order. }
              frame: { type: integer, description: "Sequences only: the bucket's frame." }
              x: { type: integer }
              y: { type: integer }
              w: { type: integer }
              h: { type: integer }
              status: { type: string, enum: [queued, rendering, done] }
              worker: { type: [string, "null"], description: "Lease owner id (`serve:NAME`, `worker:NAME`) that claimed it last." }
              started_at: { type: [string, "null"], format: date-time, description: Its last claim. }
              finished_at: { type: [string, "null"], format: date-time, description: When its tile was stored (done buckets). }
              render_ms: { type: integer, description: Render time of the stored tile. }
              rays: { type: integer }
              attempts: { type: integer, description: Times claimed. }
              renders: { type: integer, description: Renders whose tile was stored (1 for a bucket rendered once, also across requeues that kept it). }
              failures: { type: integer, description: Failed renders since the last requeue. }

    Frame:
      type: object
      required: [frame, scene_file, status, width, height, buckets_done, buckets_total,
                 progress, finished_at, links]
      properties:
        frame: { type: integer }
        scene_file: { type: string, description: The frame's scene file in the upload. }
        status:
          type: string
          enum: [queued, rendering, done]
          description: "`done`: its images can be downloaded."
        width: { type: integer }
        height: { type: integer }
        buckets_done: { type: integer }
        buckets_total: { type: integer }
        progress: { type: number, minimum: 0, maximum: 1 }
        finished_at: { type: [string, "null"], format: date-time }
        links:
          type: object
          properties:
            self: { type: string }
            image_exr: { type: string }
            image_png: { type: string }
            preview_png: { type: string }

    FrameEvent:
      type: object
      properties:
        frame: { type: integer }
        frames_done: { type: integer }
        frames_total: { type: integer }

    BucketEvent:
      type: object
      properties:
        index: { type: integer, description: Position in the scene's bucket order. }
        x: { type: integer }
        y: { type: integer }
        w: { type: integer }
        h: { type: integer }
        buckets_done: { type: integer }
        buckets_total: { type: integer }
        progress: { type: number }
        frame: { type: integer, description: "Sequences only: the bucket's frame." }
        eta_seconds:
          type: [number, "null"]
          description: The job's latest ETA (as on the Job; refreshed at most once a second).
