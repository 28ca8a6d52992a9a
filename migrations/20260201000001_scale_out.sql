-- Scale-out: many processes (API replicas, remote workers) share one
-- PostgreSQL database. Portable SQL, like the first migration.

-- Progress counters per (job, lease owner) instead of on the job row. With
-- counters on `jobs`, every bucket completion of every worker updates the
-- same row, so each completion waits for the previous one's commit (its WAL
-- flush): a few hundred buckets per second at most. One row per owner has no
-- writer but its owner; a job's progress is the sum of its rows.
CREATE TABLE job_progress (
    job_id         TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    owner          TEXT NOT NULL,
    buckets_done   BIGINT NOT NULL DEFAULT 0,
    rays           BIGINT NOT NULL DEFAULT 0,
    render_ms      BIGINT NOT NULL DEFAULT 0,
    PRIMARY KEY (job_id, owner)
);

INSERT INTO job_progress (job_id, owner, buckets_done, rays, render_ms)
    SELECT id, 'migrated', buckets_done, rays, render_ms FROM jobs
    WHERE buckets_done > 0 OR rays > 0 OR render_ms > 0;

ALTER TABLE jobs DROP COLUMN buckets_done;
ALTER TABLE jobs DROP COLUMN rays;
ALTER TABLE jobs DROP COLUMN render_ms;

-- Shared storage on PostgreSQL: what SQLite mode keeps as files under
-- DATA/jobs/ID/ lives here, so every server and worker sees it without a
-- shared volume. Files are split into parts (at most 4 MiB each) so no
-- value comes near PostgreSQL's 1 GiB limit and downloads stream.
CREATE TABLE job_files (
    job_id   TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    path     TEXT NOT NULL,           -- 'scene/<path in the upload>' | 'result/image.exr' | ...
    part     BIGINT NOT NULL,         -- 0, 1, ... in file order
    data     BYTEA NOT NULL,
    PRIMARY KEY (job_id, path, part)
);

-- A finished bucket's pixels (the tile file format), written in the same
-- statement or transaction that records the bucket as done by its lease
-- owner. No foreign key: its check would lock the job row for every bucket
-- (a hot spot); a tile is only written with its bucket row, and deleting a
-- job deletes its tiles.
CREATE TABLE tiles (
    job_id   TEXT NOT NULL,
    idx      BIGINT NOT NULL,
    data     BYTEA NOT NULL,
    PRIMARY KEY (job_id, idx)
);

-- Bucket indexes over what changes: every claim and completion rewrites the
-- bucket row, and with an index on all states the front of the queue fills
-- with entries of buckets long done, which every claim steps over until
-- vacuum. Partial indexes hold only open buckets and current leases.
-- (Queries repeat the predicate verbatim, as SQLite needs to use them.)
DROP INDEX buckets_by_state;
DROP INDEX buckets_by_owner;
CREATE INDEX buckets_open ON buckets (job_id, state, idx) WHERE state <> 'done';
CREATE INDEX buckets_leased ON buckets (owner) WHERE state = 'leased';
