-- Sequences: one job renders many frames (one scene file per frame). Portable
-- SQL, like the first migrations. A one-image job has no `job_frames` rows and
-- NULL in the new columns, and behaves exactly as before.

-- The frame pattern (`shot.####.sc`) and frame set (`1-240x2`) as submitted.
ALTER TABLE jobs ADD COLUMN frame_pattern TEXT;
ALTER TABLE jobs ADD COLUMN frame_spec TEXT;

-- The frame number of a sequence's bucket. Bucket indexes run on across the
-- frames in frame order, so claiming by index renders frames in order and
-- the next frame's buckets start while the last ones of a frame finish.
ALTER TABLE buckets ADD COLUMN frame BIGINT;

-- One frame of a sequence: its scene file, size, and its buckets (indexes
-- first_idx .. first_idx + buckets - 1). Its images are assembled by one
-- process, claimed like a lease, as soon as its buckets are done.
CREATE TABLE job_frames (
    job_id           TEXT NOT NULL REFERENCES jobs (id) ON DELETE CASCADE,
    frame            BIGINT NOT NULL,
    ordinal          BIGINT NOT NULL,       -- 0, 1, ... in frame order
    scene_file       TEXT NOT NULL,
    width            BIGINT NOT NULL,
    height           BIGINT NOT NULL,
    first_idx        BIGINT NOT NULL,
    buckets          BIGINT NOT NULL,
    status           TEXT NOT NULL DEFAULT 'pending',  -- pending | done
    assembler        TEXT,
    assemble_expires BIGINT,
    finished_at      BIGINT,
    PRIMARY KEY (job_id, frame)
);
CREATE INDEX job_frames_by_ordinal ON job_frames (job_id, ordinal);
