-- Content-addressed assets: every uploaded file is stored once per server by
-- its SHA-256, however many jobs (or frames) use it. Portable SQL, like the
-- first migrations.

-- One stored file. `refs` counts the `job_blobs` rows naming it; a blob whose
-- last job is deleted goes with it (in the deleting transaction). A blob put
-- with `PUT /v1/blobs/{sha256}` and not (yet) used by a job has refs = 0 and
-- is removed once `touched_at` is old (see the API's blob routes).
CREATE TABLE blobs (
    sha256      TEXT PRIMARY KEY,         -- 64 lowercase hex digits
    size        BIGINT NOT NULL,
    refs        BIGINT NOT NULL DEFAULT 0,
    created_at  BIGINT NOT NULL,
    touched_at  BIGINT NOT NULL
);
CREATE INDEX blobs_unreferenced ON blobs (touched_at) WHERE refs = 0;

-- Which blob each file of a job's scene folder is (its path relative to the
-- folder). Also what per-job disk accounting reads: the bytes of a job are
-- the sizes of its blobs.
CREATE TABLE job_blobs (
    job_id   TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    path     TEXT NOT NULL,
    sha256   TEXT NOT NULL,
    PRIMARY KEY (job_id, path)
);
CREATE INDEX job_blobs_by_blob ON job_blobs (sha256);

-- A blob's bytes with database storage (PostgreSQL), in parts of at most
-- 4 MiB like `job_files`. With file storage (SQLite) the bytes live under
-- DATA/blobs/ and this table stays empty.
CREATE TABLE blob_parts (
    sha256   TEXT NOT NULL,
    part     BIGINT NOT NULL,
    data     BYTEA NOT NULL,
    PRIMARY KEY (sha256, part)
);

-- A sequence frame's camera for its EXR header (the `ExrCamera` JSON taken
-- from the frame's scene at submission; NULL without a camera).
ALTER TABLE job_frames ADD COLUMN camera TEXT;
