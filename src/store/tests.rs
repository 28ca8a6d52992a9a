//! Store tests, each run against a real SQLite file and a real PostgreSQL
//! database (a fresh one per test on `SUNFARM_TEST_POSTGRES_URL`).
use super::*;

#[derive(Clone, Copy, Debug)]
enum Db {
    Sqlite,
    Postgres,
}

/// Keeps a test's database alive.
struct Guard {
    dir: tempfile::TempDir,
    _db: Option<temp_db::TempDatabase>,
}

impl Guard {
    fn path(&self) -> &std::path::Path {
        self.dir.path()
    }
}

/// A fresh store: a SQLite file, or a fresh PostgreSQL database (see
/// [`temp_db::server_url`]); every test runs on both, which keeps the schema
/// and queries portable.
async fn temp_store(db: Db) -> (Guard, Store) {
    let dir = tempfile::tempdir().unwrap();
    match db {
        Db::Sqlite => {
            let store = Store::open_sqlite(&dir.path().join("sunfarm.db"))
                .await
                .unwrap();
            (Guard { dir, _db: None }, store)
        }
        Db::Postgres => {
            let pg = temp_db::TempDatabase::create()
                .await
                .expect("PostgreSQL for the store tests (set SUNFARM_TEST_POSTGRES_URL)");
            let store = Store::connect(pg.url()).await.unwrap();
            (Guard { dir, _db: Some(pg) }, store)
        }
    }
}

/// Runs each listed `async fn name(db: Db)` as a test on SQLite and on PostgreSQL.
macro_rules! on_both_backends {
    ($($name:ident),* $(,)?) => {
        mod sqlite {
            $( #[tokio::test] async fn $name() { super::$name(super::Db::Sqlite).await; } )*
        }
        mod postgres {
            $( #[tokio::test] async fn $name() { super::$name(super::Db::Postgres).await; } )*
        }
    };
}

fn done<'a>(
    job_id: &'a str,
    idx: i64,
    owner: &'a str,
    rays: i64,
    ms: i64,
    now: i64,
) -> BucketDone<'a> {
    BucketDone {
        job_id,
        idx,
        owner,
        rays,
        render_ms: ms,
        now,
        tile: None,
    }
}

fn new_job(id: &str, priority: i64, created_at: i64, buckets: usize) -> NewJob {
    NewJob {
        id: id.to_string(),
        name: format!("job {id}"),
        priority,
        scene_file: "scene.sc".into(),
        width: 64,
        height: 48,
        warnings: serde_json::json!(["w1"]),
        created_at,
        buckets: (0..buckets)
            .map(|i| NewBucket {
                x: (i as i64 % 2) * 32,
                y: (i as i64 / 2) * 32,
                w: 32,
                h: 16,
            })
            .collect(),
        files: Vec::new(),
        blobs: Vec::new(),
        sequence: None,
        requires: String::new(),
        notify_url: None,
    }
}

async fn opens_in_wal_mode_and_reopens(db: Db) {
    let (dir, store) = temp_store(db).await;
    if store.backend() != Backend::Sqlite {
        return;
    }
    let row = sqlx::query("PRAGMA journal_mode")
        .fetch_one(store.pool())
        .await
        .unwrap();
    let mode: String = sqlx::Row::try_get(&row, 0).unwrap();
    assert_eq!(mode.to_lowercase(), "wal");
    store.insert_job(&new_job("a", 50, 1, 3)).await.unwrap();
    store.close().await;
    let again = Store::open_sqlite(&dir.path().join("sunfarm.db"))
        .await
        .unwrap();
    let job = again.job("a").await.unwrap().unwrap();
    assert_eq!(job.buckets_total, 3);
    assert_eq!(job.warnings, serde_json::json!(["w1"]));
    assert_eq!(job.status, JobStatus::Queued);
}

async fn claims_by_priority_then_age_then_bucket_order(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store
        .insert_job(&new_job("old-low", 10, 1, 2))
        .await
        .unwrap();
    store
        .insert_job(&new_job("old-high", 90, 2, 2))
        .await
        .unwrap();
    store
        .insert_job(&new_job("new-high", 90, 3, 1))
        .await
        .unwrap();
    let mut order = Vec::new();
    while let Some(c) = store.claim_bucket("w", 100, 1000).await.unwrap() {
        order.push((c.job_id, c.idx));
    }
    let expect = [
        ("old-high", 0),
        ("old-high", 1),
        ("new-high", 0),
        ("old-low", 0),
        ("old-low", 1),
    ];
    let expect: Vec<(String, i64)> = expect.iter().map(|(j, i)| (j.to_string(), *i)).collect();
    assert_eq!(order, expect);
}

async fn priority_change_reorders_remaining_buckets(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("a", 50, 1, 2)).await.unwrap();
    store.insert_job(&new_job("b", 50, 2, 2)).await.unwrap();
    assert_eq!(
        store
            .claim_bucket("w", 0, 10)
            .await
            .unwrap()
            .unwrap()
            .job_id,
        "a"
    );
    store.set_priority("b", 60).await.unwrap().unwrap();
    let next = store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
    assert_eq!((next.job_id.as_str(), next.idx), ("b", 0));
}

async fn canceled_and_finished_jobs_are_not_claimed(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("a", 50, 1, 2)).await.unwrap();
    let (job, changed) = store.cancel_job("a", 5).await.unwrap().unwrap();
    assert!(changed);
    assert_eq!(job.status, JobStatus::Canceled);
    assert_eq!(job.finished_at, Some(5));
    assert!(store.claim_bucket("w", 0, 10).await.unwrap().is_none());
    // Canceling again changes nothing.
    assert!(!store.cancel_job("a", 6).await.unwrap().unwrap().1);
    assert!(store.cancel_job("nope", 6).await.unwrap().is_none());
}

async fn complete_counts_renders_and_drops_lost_leases(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("a", 50, 1, 2)).await.unwrap();
    let c0 = store.claim_bucket("w1", 0, 10).await.unwrap().unwrap();
    assert!(store.mark_rendering("a", 0).await.unwrap());
    assert!(!store.mark_rendering("a", 0).await.unwrap());
    let mut persisted = false;
    let out = store
        .complete_bucket(&done("a", c0.idx, "w1", 100, 7, 1), || {
            persisted = true;
            Ok(())
        })
        .await
        .unwrap();
    assert!(persisted);
    assert_eq!(
        out,
        CompleteOutcome::Recorded {
            done: 1,
            total: 2,
            status: JobStatus::Rendering
        }
    );
    // Lease of bucket 1 expires and is reclaimed by another worker.
    let c1 = store.claim_bucket("w1", 0, 10).await.unwrap().unwrap();
    assert_eq!(store.reclaim_expired_leases(11).await.unwrap(), 1);
    let c1b = store.claim_bucket("w2", 11, 10).await.unwrap().unwrap();
    assert_eq!((c1b.idx, c1b.attempts), (c1.idx, 2));
    let lost = store
        .complete_bucket(&done("a", c1.idx, "w1", 5, 5, 12), || {
            panic!("a lost lease must not persist")
        })
        .await
        .unwrap();
    assert_eq!(lost, CompleteOutcome::LeaseLost);
    let out = store
        .complete_bucket(&done("a", c1.idx, "w2", 50, 3, 13), || Ok(()))
        .await
        .unwrap();
    assert!(matches!(
        out,
        CompleteOutcome::Recorded {
            done: 2,
            total: 2,
            ..
        }
    ));
    let buckets = store.buckets_of("a").await.unwrap();
    assert!(buckets.iter().all(|b| b.is_done() && b.renders == 1));
    let job = store.job("a").await.unwrap().unwrap();
    assert_eq!((job.rays, job.render_ms), (150, 10));
}

async fn failed_persist_rolls_back(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("a", 50, 1, 1)).await.unwrap();
    let c = store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
    let err = store
        .complete_bucket(&done("a", c.idx, "w", 1, 1, 1), || {
            Err(std::io::Error::other("disk full"))
        })
        .await;
    assert!(err.is_err());
    let b = &store.buckets_of("a").await.unwrap()[0];
    assert_eq!((b.state.as_str(), b.renders), ("leased", 0));
    assert_eq!(store.job("a").await.unwrap().unwrap().buckets_done, 0);
}

async fn failures_retry_then_fail_the_job(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("a", 50, 1, 1)).await.unwrap();
    for attempt in 1..=3 {
        let c = store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
        let out = store
            .fail_bucket("a", c.idx, "w", "boom", 4, 1)
            .await
            .unwrap();
        assert_eq!(out, FailOutcome::Retry { failures: attempt });
    }
    let c = store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
    let out = store
        .fail_bucket("a", c.idx, "w", "boom", 4, 1)
        .await
        .unwrap();
    assert!(matches!(out, FailOutcome::JobFailed { ref message } if message.contains("boom")));
    let job = store.job("a").await.unwrap().unwrap();
    assert_eq!(job.status, JobStatus::Failed);
    assert!(job.error.unwrap().contains("bucket 0 failed 4 times: boom"));
    assert!(store.claim_bucket("w", 0, 10).await.unwrap().is_none());
}

/// Several buckets running out of tries together fail their job once:
/// only the first call reports it (one state change, one event).
async fn a_job_is_failed_once_by_several_buckets(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("a", 50, 1, 3)).await.unwrap();
    let claims: Vec<BucketClaim> =
        futures_util::future::join_all((0..3).map(|_| store.claim_bucket("w", 0, 10_000)))
            .await
            .into_iter()
            .map(|c| c.unwrap().unwrap())
            .collect();
    let mut failed = 0;
    for c in &claims {
        match store
            .fail_bucket("a", c.idx, "w", "boom", 1, 1)
            .await
            .unwrap()
        {
            FailOutcome::JobFailed { .. } => failed += 1,
            FailOutcome::JobEnded => {}
            other => panic!("unexpected {other:?}"),
        }
    }
    assert_eq!(failed, 1);
    let job = store.job("a").await.unwrap().unwrap();
    assert_eq!(job.status, JobStatus::Failed);
    assert!(job.error.unwrap().contains("failed 1 times: boom"));
}

async fn release_and_renew_leases(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("a", 50, 1, 3)).await.unwrap();
    let b = store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
    let c = store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
    let both = [("a".to_string(), b.idx), ("a".to_string(), c.idx)];
    assert_eq!(store.renew_leases("w", 1000, &both).await.unwrap(), 2);
    // Only the owner renews, and only the buckets it names.
    assert_eq!(store.renew_leases("other", 2000, &both).await.unwrap(), 0);
    assert_eq!(store.renew_leases("w", 1000, &[]).await.unwrap(), 0);
    assert_eq!(store.reclaim_expired_leases(500).await.unwrap(), 0);
    assert!(store.release_bucket("a", c.idx, "w").await.unwrap());
    assert_eq!(store.release_leases_of("w").await.unwrap(), 1);
    assert_eq!(store.queue_depth().await.unwrap(), 3);
}

async fn assembly_is_claimed_once(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("a", 50, 1, 1)).await.unwrap();
    let c = store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
    store.mark_rendering("a", 0).await.unwrap();
    assert!(!store.claim_assembly("a", "w", 0, 100).await.unwrap());
    store
        .complete_bucket(&done("a", c.idx, "w", 1, 1, 1), || Ok(()))
        .await
        .unwrap();
    assert_eq!(
        store.jobs_awaiting_assembly("w", 1).await.unwrap(),
        vec!["a".to_string()]
    );
    assert!(store.claim_assembly("a", "w", 1, 100).await.unwrap());
    assert!(!store.claim_assembly("a", "other", 50, 150).await.unwrap());
    assert!(!store.complete_job("a", "other", 60).await.unwrap());
    assert!(store.complete_job("a", "w", 60).await.unwrap());
    let job = store.job("a").await.unwrap().unwrap();
    assert_eq!(
        (job.status, job.finished_at),
        (JobStatus::Completed, Some(60))
    );
}

async fn list_filters_and_paginates_newest_first(db: Db) {
    let (_dir, store) = temp_store(db).await;
    for (i, id) in ["j1", "j2", "j3", "j4", "j5"].iter().enumerate() {
        store
            .insert_job(&new_job(id, 50, i as i64, 1))
            .await
            .unwrap();
    }
    store.cancel_job("j2", 9).await.unwrap();
    store.cancel_job("j4", 9).await.unwrap();
    let page = store
        .list_jobs(&ListFilter {
            limit: 2,
            ..Default::default()
        })
        .await
        .unwrap();
    let ids: Vec<_> = page.iter().map(|j| j.id.as_str()).collect();
    assert_eq!(ids, ["j5", "j4"]);
    let page = store
        .list_jobs(&ListFilter {
            limit: 10,
            before: Some("j4".into()),
            status: Some(JobStatus::Queued),
            ..Default::default()
        })
        .await
        .unwrap();
    let ids: Vec<_> = page.iter().map(|j| j.id.as_str()).collect();
    assert_eq!(ids, ["j3", "j1"]);
    let counts = store.count_jobs_by_status().await.unwrap();
    assert!(counts.contains(&(JobStatus::Queued, 3)));
    assert!(counts.contains(&(JobStatus::Canceled, 2)));
    assert!(counts.contains(&(JobStatus::Failed, 0)));
}

async fn delete_removes_job_and_buckets(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("a", 50, 1, 300)).await.unwrap();
    assert_eq!(store.buckets_of("a").await.unwrap().len(), 300);
    assert!(store.delete_job("a").await.unwrap());
    assert!(!store.delete_job("a").await.unwrap());
    assert!(store.job("a").await.unwrap().is_none());
    assert!(store.buckets_of("a").await.unwrap().is_empty());
}

async fn concurrent_claimers_never_share_a_bucket(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("a", 50, 1, 60)).await.unwrap();
    let mut tasks = Vec::new();
    for w in 0..6 {
        let store = store.clone();
        tasks.push(tokio::spawn(async move {
            let owner = format!("w{w}");
            let mut got = Vec::new();
            while let Some(c) = store.claim_bucket(&owner, 0, 1000).await.unwrap() {
                got.push(c.idx);
            }
            got
        }));
    }
    let mut all = Vec::new();
    for t in tasks {
        all.extend(t.await.unwrap());
    }
    all.sort();
    assert_eq!(all, (0..60).collect::<Vec<i64>>());
}

async fn workers_register_and_heartbeat(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store
        .register_worker("serve:h", "h", "serve", 2, 1)
        .await
        .unwrap();
    store.worker_heartbeat("serve:h", 5).await.unwrap();
    store.worker_stopped("serve:h", 6).await.unwrap();
    store
        .register_worker("serve:h", "h", "serve", 4, 7)
        .await
        .unwrap();
    let row = sqlx::query("SELECT threads, stopped_at FROM workers WHERE id = $1")
        .bind("serve:h")
        .fetch_one(store.pool())
        .await
        .unwrap();
    let threads: i64 = sqlx::Row::try_get(&row, "threads").unwrap();
    let stopped: Option<i64> = sqlx::Row::try_get(&row, "stopped_at").unwrap();
    assert_eq!((threads, stopped), (4, None));
}

async fn a_job_with_fewer_buckets_than_threads_leaves_room_for_the_next(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("first", 50, 1, 1)).await.unwrap();
    store
        .insert_job(&new_job("second", 50, 2, 3))
        .await
        .unwrap();
    // Two render threads claim while the first job's only bucket is in flight.
    let a = store.claim_bucket("w", 0, 100).await.unwrap().unwrap();
    let b = store.claim_bucket("w", 0, 100).await.unwrap().unwrap();
    assert_eq!((a.job_id.as_str(), b.job_id.as_str()), ("first", "second"));
}

async fn bucket_summary_counts_renders_and_failures(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("a", 50, 1, 3)).await.unwrap();
    assert_eq!(
        store.bucket_summary("a").await.unwrap(),
        BucketSummary::default()
    );
    let c = store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
    store.fail_bucket("a", c.idx, "w", "x", 4, 0).await.unwrap();
    while let Some(c) = store.claim_bucket("w", 0, 10).await.unwrap() {
        store
            .complete_bucket(&done("a", c.idx, "w", 1, 1, 1), || Ok(()))
            .await
            .unwrap();
    }
    let s = store.bucket_summary("a").await.unwrap();
    assert_eq!(
        (s.renders_min, s.renders_max, s.renders_total, s.failures),
        (1, 1, 3, 1)
    );
}

async fn files_tiles_and_results_round_trip(db: Db) {
    let (dir, store) = temp_store(db).await;
    let big: Vec<u8> = (0..blobs::PART_BYTES * 2 + 5)
        .map(|i| (i % 251) as u8)
        .collect();
    let files = [
        ("scene/scene.sc", b"image {}".to_vec()),
        ("scene/tex/empty.png", Vec::new()),
        ("scene/mesh.obj", big.clone()),
    ];
    let mut job = new_job("a", 50, 1, 2);
    for (path, bytes) in &files {
        let local = dir.path().join(path.replace('/', "_"));
        std::fs::write(&local, bytes).unwrap();
        job.files.push((path.to_string(), local));
    }
    store.insert_job(&job).await.unwrap();
    let listed = store.job_files("a", blobs::SCENE_PREFIX).await.unwrap();
    let expect: Vec<(String, i64)> = vec![
        ("scene/mesh.obj".into(), big.len() as i64),
        ("scene/scene.sc".into(), 8),
        ("scene/tex/empty.png".into(), 0),
    ];
    assert_eq!(listed, expect);
    assert_eq!(
        store.job_file_parts("a", "scene/mesh.obj").await.unwrap(),
        3
    );
    for (path, bytes) in &files {
        let back = dir.path().join("back");
        store.read_job_file_to("a", path, &back).await.unwrap();
        assert_eq!(&std::fs::read(&back).unwrap(), bytes, "{path}");
    }

    // A tile is stored with its bucket, and only by the lease owner.
    let c0 = store.claim_bucket("w1", 0, 10).await.unwrap().unwrap();
    let c1 = store.claim_bucket("w1", 0, 10).await.unwrap().unwrap();
    store.mark_rendering("a", 0).await.unwrap();
    let mut d = done("a", c0.idx, "w1", 1, 1, 1);
    d.tile = Some(b"tile zero");
    store.complete_bucket(&d, || Ok(())).await.unwrap();
    let mut lost = done("a", c1.idx, "intruder", 1, 1, 1);
    lost.tile = Some(b"not mine");
    assert_eq!(
        store.complete_bucket(&lost, || Ok(())).await.unwrap(),
        CompleteOutcome::LeaseLost
    );
    assert_eq!(
        store.tiles_of("a").await.unwrap(),
        vec![(c0.idx, b"tile zero".to_vec())]
    );
    let mut d = done("a", c1.idx, "w1", 1, 1, 2);
    d.tile = Some(b"tile one");
    store.complete_bucket(&d, || Ok(())).await.unwrap();
    assert_eq!(store.tiles_of("a").await.unwrap().len(), 2);

    // Results are stored only by the assembler, together with completion.
    let exr = dir.path().join("image.exr");
    std::fs::write(&exr, b"exr bytes").unwrap();
    let results = [("result/image.exr".to_string(), exr.as_path())];
    assert!(!store
        .complete_job_with_files("a", "w1", 5, &results)
        .await
        .unwrap());
    assert!(store.job_files("a", "result/").await.unwrap().is_empty());
    assert!(store.claim_assembly("a", "w1", 3, 100).await.unwrap());
    assert!(store
        .complete_job_with_files("a", "w1", 5, &results)
        .await
        .unwrap());
    let job = store.job("a").await.unwrap().unwrap();
    assert_eq!((job.status, job.buckets_done), (JobStatus::Completed, 2));
    assert_eq!(
        store
            .job_file_part("a", "result/image.exr", 0)
            .await
            .unwrap(),
        b"exr bytes"
    );

    assert!(store.delete_job("a").await.unwrap());
    assert!(store.tiles_of("a").await.unwrap().is_empty());
    assert!(store.job_files("a", "").await.unwrap().is_empty());
}

async fn progress_sums_over_owners(db: Db) {
    let (_dir, store) = temp_store(db).await;
    store.insert_job(&new_job("a", 50, 1, 3)).await.unwrap();
    for (owner, rays) in [("w1", 10), ("w2", 20), ("w1", 30)] {
        let c = store.claim_bucket(owner, 0, 10).await.unwrap().unwrap();
        let out = store
            .complete_bucket(&done("a", c.idx, owner, rays, rays / 10, 1), || Ok(()))
            .await
            .unwrap();
        assert!(matches!(out, CompleteOutcome::Recorded { total: 3, .. }));
    }
    let job = store.job("a").await.unwrap().unwrap();
    assert_eq!((job.buckets_done, job.rays, job.render_ms), (3, 60, 6));
    let filter = ListFilter {
        limit: 5,
        ..Default::default()
    };
    assert_eq!(store.list_jobs(&filter).await.unwrap()[0].buckets_done, 3);
}

async fn notifications_reach_every_listener(db: Db) {
    let (_dir, store) = temp_store(db).await;
    let Some(mut first) = store.listen().await.unwrap() else {
        // SQLite: one process, nothing to listen to.
        assert!(matches!(db, Db::Sqlite));
        store.notify("ignored").await.unwrap();
        return;
    };
    let mut second = store.listen().await.unwrap().unwrap();
    store.notify("hello").await.unwrap();
    store.notify("again").await.unwrap();
    for listener in [&mut first, &mut second] {
        for expect in ["hello", "again"] {
            let got = tokio::time::timeout(std::time::Duration::from_secs(10), listener.recv())
                .await
                .unwrap()
                .unwrap();
            assert_eq!(got.as_deref(), Some(expect));
        }
    }
}

/// Blobs shared by two jobs (and twice within one) are stored once and
/// removed with their last job; a blob put ahead of a job is kept until swept.
async fn blobs_are_counted_and_removed_with_their_last_job(db: Db) {
    let (dir, store) = temp_store(db).await;
    let (a, b) = ("a".repeat(64), "b".repeat(64));
    let big: Vec<u8> = (0..(super::blobs::PART_BYTES + 5))
        .map(|i| i as u8)
        .collect();
    let local = dir.path().join("big");
    std::fs::write(&local, &big).unwrap();
    let blob = |path: &str, sha: &str| JobBlob {
        path: path.into(),
        sha256: sha.into(),
        size: big.len() as i64,
        source: Some(local.clone()),
    };
    let mut one = new_job("one", 50, 1, 1);
    one.blobs = vec![blob("x.obj", &a), blob("copy/x.obj", &a), blob("y.png", &b)];
    store.insert_job(&one).await.unwrap();
    let mut two = new_job("two", 50, 2, 1);
    two.blobs = vec![blob("x.obj", &a)];
    store.insert_job(&two).await.unwrap();
    assert_eq!(store.blob(&a).await.unwrap().unwrap().refs, 3);
    assert_eq!(
        store.job_blob_bytes("one").await.unwrap(),
        2 * big.len() as i64
    );
    assert_eq!(store.job_blob_files("two").await.unwrap().len(), 1);
    let back = dir.path().join("back");
    assert!(store.read_blob_to(&a, &back).await.unwrap());
    assert_eq!(std::fs::read(&back).unwrap(), big);

    let (gone, removed) = store.delete_job_and_blobs("one").await.unwrap();
    assert!(gone);
    assert_eq!(removed, vec![b.clone()]);
    assert_eq!(store.blob(&a).await.unwrap().unwrap().refs, 1);
    assert!(store.blob(&b).await.unwrap().is_none());
    let (_, removed) = store.delete_job_and_blobs("two").await.unwrap();
    assert_eq!(removed, vec![a.clone()]);
    assert!(store.blob(&a).await.unwrap().is_none());
    assert!(!store.read_blob_to(&a, &back).await.unwrap());

    // Put by a client: unused until a job names it; swept once old.
    store.put_blob(&a, 3, None, 10).await.unwrap();
    assert_eq!(store.unused_blob_bytes().await.unwrap(), 3);
    assert!(store.sweep_unused_blobs(10).await.unwrap().is_empty());
    assert_eq!(store.sweep_unused_blobs(11).await.unwrap(), vec![a.clone()]);
    assert_eq!(store.unused_blob_bytes().await.unwrap(), 0);
}

on_both_backends!(
    opens_in_wal_mode_and_reopens,
    claims_by_priority_then_age_then_bucket_order,
    priority_change_reorders_remaining_buckets,
    canceled_and_finished_jobs_are_not_claimed,
    complete_counts_renders_and_drops_lost_leases,
    failed_persist_rolls_back,
    failures_retry_then_fail_the_job,
    release_and_renew_leases,
    assembly_is_claimed_once,
    list_filters_and_paginates_newest_first,
    delete_removes_job_and_buckets,
    concurrent_claimers_never_share_a_bucket,
    workers_register_and_heartbeat,
    a_job_with_fewer_buckets_than_threads_leaves_room_for_the_next,
    bucket_summary_counts_renders_and_failures,
    files_tiles_and_results_round_trip,
    progress_sums_over_owners,
    notifications_reach_every_listener,
    a_job_is_failed_once_by_several_buckets,
    blobs_are_counted_and_removed_with_their_last_job,
);

/// Sets `PRAGMA max_page_count` on every connection of the (SQLite) pool:
/// the pragma is per connection, so hold all of them at once.
async fn cap_pages(store: &Store, pages: i64) {
    let mut held = Vec::new();
    for _ in 0..8 {
        held.push(store.pool().acquire().await.unwrap());
    }
    for conn in &mut held {
        sqlx::query(&format!("PRAGMA max_page_count = {pages}"))
            .execute(&mut **conn)
            .await
            .unwrap();
    }
}

/// SQLITE_FULL inside a transaction (the database file may not grow), then
/// room again: later writes work without a restart, from this store and
/// from another connection to the same file (no pooled connection is left
/// holding the write lock inside a transaction).
#[tokio::test]
async fn sqlite_full_in_a_transaction_then_room_again() {
    let (dir, store) = temp_store(Db::Sqlite).await;
    store.insert_job(&new_job("a", 50, 1, 4)).await.unwrap();
    let row = sqlx::query("PRAGMA page_count")
        .fetch_one(store.pool())
        .await
        .unwrap();
    let pages: i64 = sqlx::Row::try_get(&row, 0).unwrap();
    cap_pages(&store, pages).await;

    // Too big for the capped file: each fails inside its transaction.
    for i in 0..3 {
        let err = store
            .insert_job(&new_job(&format!("big{i}"), 50, 2, 3000))
            .await
            .unwrap_err();
        assert!(err.is_transient(), "{err}");
        assert!(err.to_string().contains("full"), "{err}");
    }
    let c = store.claim_bucket("w", 0, 10_000).await.unwrap().unwrap();
    let mut tile = done("a", c.idx, "w", 1, 1, 3);
    let big_tile = vec![7u8; 4 << 20];
    tile.tile = Some(&big_tile);
    let err = store.complete_bucket(&tile, || Ok(())).await.unwrap_err();
    assert!(err.is_transient(), "{err}");

    cap_pages(&store, 1_073_741_823).await;
    // Transactions that roll back, spread over the pooled connections: on a
    // connection whose transaction count went stale, each would leave a real
    // transaction (and the write lock) open.
    let rollbacks = (0..16).map(|_| {
        let store = store.clone();
        async move { store.fail_bucket("a", 3, "nobody", "x", 4, 5).await }
    });
    for r in futures_util::future::join_all(rollbacks).await {
        assert_eq!(r.unwrap(), FailOutcome::LeaseLost);
    }
    // Writes work again, on every pooled connection...
    let writes = (0..16).map(|i| {
        let store = store.clone();
        async move {
            store
                .insert_job(&new_job(&format!("after{i}"), 50, 3, 300))
                .await
        }
    });
    let written = tokio::time::timeout(
        std::time::Duration::from_secs(5),
        futures_util::future::join_all(writes),
    )
    .await
    .expect("writes waited on a stuck lock");
    for r in written {
        r.unwrap();
    }
    assert!(store.complete_bucket(&tile, || Ok(())).await.is_ok());
    // ...and for another process's connections: no write lock is stuck.
    let other = Store::connect_with(
        &format!("sqlite://{}", dir.path().join("sunfarm.db").display()),
        1,
    )
    .await
    .unwrap();
    let quick = tokio::time::timeout(
        std::time::Duration::from_secs(5),
        other.insert_job(&new_job("other", 50, 4, 3)),
    )
    .await
    .expect("a write from another connection waited on a stuck lock");
    quick.unwrap();
    assert!(store.job("big0").await.unwrap().is_none());
    assert_eq!(store.job("a").await.unwrap().unwrap().buckets_done, 1);
}

#[test]
fn values_list_numbers_every_placeholder_once() {
    assert_eq!(values_list(1, 2, ""), "($1, $2)");
    assert_eq!(
        values_list(2, 3, ", 'queued'"),
        "($1, $2, $3, 'queued'),($4, $5, $6, 'queued')"
    );
    assert_eq!(values_list(0, 3, ""), "");
}
