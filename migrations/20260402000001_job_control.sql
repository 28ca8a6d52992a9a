-- Job control (issue 15): pause/resume, requeue, the bucket timeline.
-- Portable SQL, like the first migrations.

-- How many times the job has been started: 1 at submit, one more per
-- requeue (which keeps the job's id, buckets and history).
ALTER TABLE jobs ADD COLUMN attempts BIGINT NOT NULL DEFAULT 1;

-- The bucket timeline: who claimed a bucket last and when. A done bucket's
-- `worker` is the lease owner that stored its tile (a completion needs the
-- lease, and every claim rewrites both columns).
ALTER TABLE buckets ADD COLUMN worker TEXT;
ALTER TABLE buckets ADD COLUMN started_at BIGINT;
