-- Users, ownership, audit and fair share (issue 16). Portable SQL, like the
-- first migrations. Jobs submitted before this (or on an open server) have
-- no owner: NULL, shown as `owner: null`.

-- The user who submitted the job (a name from the users file). Not called
-- `owner`: buckets.owner is the lease holder, and an unqualified `owner` in a
-- subquery over jobs would silently change meaning.
ALTER TABLE jobs ADD COLUMN submitted_by TEXT;
-- Quota counts (a user's active jobs) and `?owner=` lists.
CREATE INDEX jobs_by_submitter ON jobs (submitted_by, status);

-- Serialises one user's submissions for the quota check: the submit
-- transaction writes this row first, so on PostgreSQL a concurrent submit of
-- the same user waits for the first one's commit (SQLite has one writer).
CREATE TABLE user_quota_locks (
    name      TEXT PRIMARY KEY,
    submits   BIGINT NOT NULL DEFAULT 0
);

-- Fair share: the turn (a counter over all users) at which each user's job
-- last got a bucket. The claim serves the user whose turn is oldest first.
CREATE TABLE owner_turns (
    owner      TEXT PRIMARY KEY,      -- jobs.submitted_by, '' for no owner
    last_turn  BIGINT NOT NULL
);

-- Every state-changing request: who, what, which job, when, result.
CREATE TABLE audit_log (
    id        TEXT PRIMARY KEY,       -- UUIDv7: sorts by time
    at        BIGINT NOT NULL,        -- ms since the Unix epoch
    actor     TEXT,                   -- user name; NULL on an open server
    role      TEXT,
    action    TEXT NOT NULL,          -- submit | cancel | delete | priority | users.reload | ...
    method    TEXT NOT NULL,
    path      TEXT NOT NULL,          -- the route's pattern, e.g. /v1/jobs/{id}/cancel
    job_id    TEXT,
    status    BIGINT NOT NULL,        -- HTTP status of the answer
    client    TEXT,                   -- client address
    detail    TEXT
);
CREATE INDEX audit_log_by_actor ON audit_log (actor, id);
