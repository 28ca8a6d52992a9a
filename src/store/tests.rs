//! Store tests against a real SQLite file.
use super::*;

/// A fresh store: a SQLite file, or, with `SUNFARM_TEST_POSTGRES_URL` set, a
/// fresh schema in that PostgreSQL database (the same tests check that the
/// schema and queries are portable).
async fn temp_store() -> (tempfile::TempDir, Store) {
    let dir = tempfile::tempdir().unwrap();
    if let Ok(url) = std::env::var("SUNFARM_TEST_POSTGRES_URL") {
        use sqlx::Connection;
        sqlx::any::install_default_drivers();
        let schema = format!("t_{}", uuid::Uuid::now_v7().simple());
        let mut conn = sqlx::AnyConnection::connect(&url).await.unwrap();
        sqlx::query(&format!("CREATE SCHEMA {schema}"))
            .execute(&mut conn)
            .await
            .unwrap();
        let sep = if url.contains('?') { '&' } else { '?' };
        let url = format!("{url}{sep}options=-csearch_path%3D{schema}");
        return (dir, Store::connect(&url).await.unwrap());
    }
    let store = Store::open_sqlite(&dir.path().join("sunfarm.db"))
        .await
        .unwrap();
    (dir, store)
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
    }
}

#[tokio::test]
async fn opens_in_wal_mode_and_reopens() {
    let (dir, store) = temp_store().await;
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

#[tokio::test]
async fn claims_by_priority_then_age_then_bucket_order() {
    let (_dir, store) = temp_store().await;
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

#[tokio::test]
async fn priority_change_reorders_remaining_buckets() {
    let (_dir, store) = temp_store().await;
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

#[tokio::test]
async fn canceled_and_finished_jobs_are_not_claimed() {
    let (_dir, store) = temp_store().await;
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

#[tokio::test]
async fn complete_counts_renders_and_drops_lost_leases() {
    let (_dir, store) = temp_store().await;
    store.insert_job(&new_job("a", 50, 1, 2)).await.unwrap();
    let c0 = store.claim_bucket("w1", 0, 10).await.unwrap().unwrap();
    assert!(store.mark_rendering("a", 0).await.unwrap());
    assert!(!store.mark_rendering("a", 0).await.unwrap());
    let mut persisted = false;
    let out = store
        .complete_bucket("a", c0.idx, "w1", 100, 7, 1, || {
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
        .complete_bucket("a", c1.idx, "w1", 5, 5, 12, || {
            panic!("a lost lease must not persist")
        })
        .await
        .unwrap();
    assert_eq!(lost, CompleteOutcome::LeaseLost);
    let out = store
        .complete_bucket("a", c1.idx, "w2", 50, 3, 13, || Ok(()))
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

#[tokio::test]
async fn failed_persist_rolls_back() {
    let (_dir, store) = temp_store().await;
    store.insert_job(&new_job("a", 50, 1, 1)).await.unwrap();
    let c = store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
    let err = store
        .complete_bucket("a", c.idx, "w", 1, 1, 1, || {
            Err(std::io::Error::other("disk full"))
        })
        .await;
    assert!(err.is_err());
    let b = &store.buckets_of("a").await.unwrap()[0];
    assert_eq!((b.state.as_str(), b.renders), ("leased", 0));
    assert_eq!(store.job("a").await.unwrap().unwrap().buckets_done, 0);
}

#[tokio::test]
async fn failures_retry_then_fail_the_job() {
    let (_dir, store) = temp_store().await;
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

#[tokio::test]
async fn release_and_renew_leases() {
    let (_dir, store) = temp_store().await;
    store.insert_job(&new_job("a", 50, 1, 3)).await.unwrap();
    store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
    let c = store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
    assert_eq!(store.renew_leases("w", 1000).await.unwrap(), 2);
    assert_eq!(store.reclaim_expired_leases(500).await.unwrap(), 0);
    assert!(store.release_bucket("a", c.idx, "w").await.unwrap());
    assert_eq!(store.release_leases_of("w").await.unwrap(), 1);
    assert_eq!(store.queue_depth().await.unwrap(), 3);
}

#[tokio::test]
async fn assembly_is_claimed_once() {
    let (_dir, store) = temp_store().await;
    store.insert_job(&new_job("a", 50, 1, 1)).await.unwrap();
    let c = store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
    store.mark_rendering("a", 0).await.unwrap();
    assert!(!store.claim_assembly("a", "w", 0, 100).await.unwrap());
    store
        .complete_bucket("a", c.idx, "w", 1, 1, 1, || Ok(()))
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

#[tokio::test]
async fn list_filters_and_paginates_newest_first() {
    let (_dir, store) = temp_store().await;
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

#[tokio::test]
async fn delete_removes_job_and_buckets() {
    let (_dir, store) = temp_store().await;
    store.insert_job(&new_job("a", 50, 1, 300)).await.unwrap();
    assert_eq!(store.buckets_of("a").await.unwrap().len(), 300);
    assert!(store.delete_job("a").await.unwrap());
    assert!(!store.delete_job("a").await.unwrap());
    assert!(store.job("a").await.unwrap().is_none());
    assert!(store.buckets_of("a").await.unwrap().is_empty());
}

#[tokio::test]
async fn concurrent_claimers_never_share_a_bucket() {
    let (_dir, store) = temp_store().await;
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

#[tokio::test]
async fn workers_register_and_heartbeat() {
    let (_dir, store) = temp_store().await;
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

#[tokio::test]
async fn a_job_with_fewer_buckets_than_threads_leaves_room_for_the_next() {
    let (_dir, store) = temp_store().await;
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

#[tokio::test]
async fn bucket_summary_counts_renders_and_failures() {
    let (_dir, store) = temp_store().await;
    store.insert_job(&new_job("a", 50, 1, 3)).await.unwrap();
    assert_eq!(
        store.bucket_summary("a").await.unwrap(),
        BucketSummary::default()
    );
    let c = store.claim_bucket("w", 0, 10).await.unwrap().unwrap();
    store.fail_bucket("a", c.idx, "w", "x", 4, 0).await.unwrap();
    while let Some(c) = store.claim_bucket("w", 0, 10).await.unwrap() {
        store
            .complete_bucket("a", c.idx, "w", 1, 1, 1, || Ok(()))
            .await
            .unwrap();
    }
    let s = store.bucket_summary("a").await.unwrap();
    assert_eq!(
        (s.renders_min, s.renders_max, s.renders_total, s.failures),
        (1, 1, 3, 1)
    );
}
