-- Workers registry, drain and tags (issue 15). Portable SQL, like the first
-- migrations.

-- What a render process reports with each heartbeat, so any API replica can
-- list it: its tags (`,a,b,`: sorted, each between commas; '' for none), the
-- lease time it heartbeats within (past it the worker shows offline), its
-- totals since start and the buckets and rays of the last minute.
ALTER TABLE workers ADD COLUMN tags TEXT NOT NULL DEFAULT '';
ALTER TABLE workers ADD COLUMN lease_ms BIGINT NOT NULL DEFAULT 30000;
ALTER TABLE workers ADD COLUMN buckets_rendered BIGINT NOT NULL DEFAULT 0;
ALTER TABLE workers ADD COLUMN minute_buckets BIGINT NOT NULL DEFAULT 0;
ALTER TABLE workers ADD COLUMN minute_rays BIGINT NOT NULL DEFAULT 0;
-- Set by `POST /v1/workers/{id}/drain`: the worker takes no more buckets
-- (a remote worker exits once its in-flight buckets are stored).
ALTER TABLE workers ADD COLUMN draining BIGINT NOT NULL DEFAULT 0;

-- The tags a worker needs to claim the job's buckets, in the workers.tags
-- form (',a,b,'; '' for none).
ALTER TABLE jobs ADD COLUMN requires TEXT NOT NULL DEFAULT '';

-- Webhooks: the URL a job's final status is POSTed to, and the final status
-- a webhook was last claimed for (one process claims each, so a webhook is
-- sent once per final status however many API replicas see the change).
ALTER TABLE jobs ADD COLUMN notify_url TEXT;
ALTER TABLE jobs ADD COLUMN notified TEXT;
-- Only jobs with a webhook, for the sweep that finds final statuses not yet
-- sent (queries repeat the predicate verbatim, as SQLite needs).
CREATE INDEX jobs_with_webhook ON jobs (finished_at) WHERE notify_url IS NOT NULL;
