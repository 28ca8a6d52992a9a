-- A PostgreSQL role for `sunfarm worker`s: only what rendering needs.
--
-- Trust model: remote workers do not use the HTTP API; they connect to the
-- farm's database and lease buckets there. Whoever holds a worker's database
-- credentials can do what this role allows, so give workers this role and
-- never the servers' (owner) role. With it a worker can claim and complete
-- buckets, store tiles and result images, and mark jobs rendering, failed or
-- completed. It cannot submit jobs, change a job's priority, name or owner,
-- delete jobs, read or write the audit log or the quota locks, or change the
-- schema. It can still read every job's scene files and images (it renders
-- them) and fail or complete any job: a worker is trusted with the jobs'
-- content and outcome, not with who may submit what.
--
-- Run as the database owner (the role `sunfarm serve` connects with), in the
-- farm's database, after the server has created the schema (it runs the
-- migrations; workers only check them):
--
--     psql "$SUNFARM_DATABASE_URL" -f deploy/postgres-worker-role.sql
--     psql "$SUNFARM_DATABASE_URL" -c "ALTER ROLE sunfarm_worker PASSWORD '…'"
--
-- and start workers with
-- --database-url postgres://sunfarm_worker:…@host/db. New tables of later
-- migrations need their grants added here.

CREATE ROLE sunfarm_worker LOGIN;

GRANT USAGE ON SCHEMA public TO sunfarm_worker;
-- Workers check that the schema is migrated (they never migrate it).
GRANT SELECT ON _sqlx_migrations TO sunfarm_worker;

-- Its own registration and heartbeat.
GRANT SELECT, INSERT, UPDATE ON workers TO sunfarm_worker;

-- Jobs: read; change only the rendering state (not priority, name, owner).
GRANT SELECT ON jobs TO sunfarm_worker;
GRANT UPDATE (status, started_at, finished_at, error, warnings, assembler, assemble_expires)
    ON jobs TO sunfarm_worker;

-- Buckets: lease, renew, complete, fail, release (never insert or delete).
GRANT SELECT ON buckets TO sunfarm_worker;
GRANT UPDATE (state, owner, lease_expires, attempts, failures, renders, rays, render_ms,
              last_error, finished_at, worker, started_at)
    ON buckets TO sunfarm_worker;

-- Progress counters, tiles, scene files and result images.
GRANT SELECT, INSERT, UPDATE ON job_progress TO sunfarm_worker;
GRANT SELECT, INSERT, UPDATE ON tiles TO sunfarm_worker;
-- DELETE: a result image is replaced whole when it is written again.
GRANT SELECT, INSERT, DELETE ON job_files TO sunfarm_worker;

-- Content-addressed scene files (blobs): read only; submissions store them.
GRANT SELECT ON blobs, job_blobs, blob_parts TO sunfarm_worker;

-- Sequences: frame assembly.
GRANT SELECT ON job_frames TO sunfarm_worker;
GRANT UPDATE (status, assembler, assemble_expires, finished_at) ON job_frames TO sunfarm_worker;

-- Fair share: the claim records whose turn it was.
GRANT SELECT, INSERT, UPDATE ON owner_turns TO sunfarm_worker;
