-- sunfarm schema. Portable SQL: the same statements run on SQLite and
-- PostgreSQL (BIGINT for every integer, TEXT for ids and enums, times as
-- milliseconds since the Unix epoch), so scale-out adds a backend, not a schema.

-- Render processes that can hold bucket leases: the embedded scheduler of
-- `sunfarm serve` and, later, remote `sunfarm worker`s. A lease owner is a
-- worker id; `last_seen` is its heartbeat.
CREATE TABLE workers (
    id          TEXT PRIMARY KEY,
    name        TEXT NOT NULL,
    kind        TEXT NOT NULL,            -- 'serve' | 'worker'
    threads     BIGINT NOT NULL,
    started_at  BIGINT NOT NULL,
    last_seen   BIGINT NOT NULL,
    stopped_at  BIGINT
);

-- One submitted scene.
CREATE TABLE jobs (
    id             TEXT PRIMARY KEY,      -- UUIDv7: sorts by creation time
    name           TEXT NOT NULL,
    status         TEXT NOT NULL,         -- queued | rendering | completed | failed | canceled
    priority       BIGINT NOT NULL,       -- 0..=100, higher first
    scene_file     TEXT NOT NULL,         -- path of the scene inside the job's scene folder
    width          BIGINT NOT NULL,
    height         BIGINT NOT NULL,
    buckets_total  BIGINT NOT NULL,
    buckets_done   BIGINT NOT NULL DEFAULT 0,
    warnings       TEXT NOT NULL DEFAULT '[]',  -- JSON array of parser warnings
    error          TEXT,
    rays           BIGINT NOT NULL DEFAULT 0,
    render_ms      BIGINT NOT NULL DEFAULT 0,   -- summed bucket render time
    created_at     BIGINT NOT NULL,
    started_at     BIGINT,
    finished_at    BIGINT,
    -- The final image is assembled by exactly one process, claimed like a lease.
    assembler      TEXT,
    assemble_expires BIGINT
);
CREATE INDEX jobs_by_status ON jobs (status, id);
CREATE INDEX jobs_by_queue_order ON jobs (priority, created_at, id);

-- One rectangle of a job's image, the unit of scheduling.
CREATE TABLE buckets (
    job_id         TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    idx            BIGINT NOT NULL,       -- position in the scene's bucket order
    x              BIGINT NOT NULL,
    y              BIGINT NOT NULL,
    w              BIGINT NOT NULL,
    h              BIGINT NOT NULL,
    state          TEXT NOT NULL,         -- queued | leased | done
    owner          TEXT,                  -- worker id holding the lease
    lease_expires  BIGINT,                -- ms; an expired lease may be reclaimed by anyone
    attempts       BIGINT NOT NULL DEFAULT 0,  -- times claimed
    failures       BIGINT NOT NULL DEFAULT 0,  -- renders that panicked or errored
    renders        BIGINT NOT NULL DEFAULT 0,  -- renders whose tile was stored
    rays           BIGINT NOT NULL DEFAULT 0,
    render_ms      BIGINT NOT NULL DEFAULT 0,
    last_error     TEXT,
    finished_at    BIGINT,
    PRIMARY KEY (job_id, idx)
);
CREATE INDEX buckets_by_state ON buckets (state, job_id, idx);
CREATE INDEX buckets_by_owner ON buckets (owner);
