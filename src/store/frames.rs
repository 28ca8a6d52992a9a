//! The frames of sequence jobs (`job_frames`): their layout over the job's
//! bucket indexes, progress, and the claim and completion of each frame's
//! assembly. One-image jobs have no rows here.
use super::buckets::BucketRecord;
use super::{Store, StoreResult};
use sqlx::any::AnyRow;
use sqlx::Row;
use std::path::Path;

/// One frame of a new sequence job, in frame order.
#[derive(Clone, Debug)]
pub struct NewFrame {
    pub frame: i64,
    pub scene_file: String,
    pub width: i64,
    pub height: i64,
    /// Its buckets' count; their rectangles are in [`super::NewJob::buckets`],
    /// frame after frame.
    pub buckets: i64,
    /// Its camera for the EXR header (`ExrCamera` as JSON).
    pub camera: Option<String>,
}

/// What makes a new job a sequence.
#[derive(Clone, Debug)]
pub struct NewSequence {
    pub pattern: String,
    pub spec: String,
    pub frames: Vec<NewFrame>,
}

/// A sequence job's frames on its job object.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FramesSummary {
    pub pattern: String,
    pub spec: String,
    pub count: i64,
    /// Frames whose images are assembled.
    pub done: i64,
}

/// A stored frame with its progress.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FrameRecord {
    pub frame: i64,
    pub ordinal: i64,
    pub scene_file: String,
    pub width: i64,
    pub height: i64,
    pub first_idx: i64,
    pub buckets: i64,
    pub buckets_done: i64,
    /// Its images are assembled.
    pub done: bool,
    pub finished_at: Option<i64>,
    /// Its camera for the EXR header (`ExrCamera` as JSON), if it has one.
    pub camera: Option<String>,
}

impl FrameRecord {
    /// Whether bucket `idx` of the job belongs to this frame.
    pub fn holds(&self, idx: i64) -> bool {
        (self.first_idx..self.first_idx + self.buckets).contains(&idx)
    }
}

const FRAME_COLUMNS: &str = "frame, ordinal, scene_file, width, height, first_idx, buckets, \
     status, finished_at, camera, \
     (SELECT CAST(COUNT(*) AS BIGINT) FROM buckets b WHERE b.job_id = job_frames.job_id \
        AND b.idx >= job_frames.first_idx AND b.idx < job_frames.first_idx + job_frames.buckets \
        AND b.state = 'done') AS buckets_done";

fn frame_from_row(row: &AnyRow) -> StoreResult<FrameRecord> {
    let status: String = row.try_get("status")?;
    Ok(FrameRecord {
        frame: row.try_get("frame")?,
        ordinal: row.try_get("ordinal")?,
        scene_file: row.try_get("scene_file")?,
        width: row.try_get("width")?,
        height: row.try_get("height")?,
        first_idx: row.try_get("first_idx")?,
        buckets: row.try_get("buckets")?,
        buckets_done: row.try_get("buckets_done")?,
        done: status == "done",
        finished_at: row.try_get("finished_at")?,
        camera: row.try_get("camera")?,
    })
}

/// SQL condition: every frame of the job in `jobs` is assembled (always
/// true for a one-image job).
pub(super) const ALL_FRAMES_DONE: &str = "NOT EXISTS (SELECT 1 FROM job_frames f \
     WHERE f.job_id = jobs.id AND f.status <> 'done')";

/// Rows per multi-row INSERT of frames.
const FRAME_INSERT_CHUNK: usize = 100;

pub(super) async fn insert_frames(
    conn: &mut sqlx::AnyConnection,
    job_id: &str,
    frames: &[NewFrame],
) -> StoreResult<()> {
    let mut first_idx = 0i64;
    let mut ordinal = 0i64;
    for chunk in frames.chunks(FRAME_INSERT_CHUNK) {
        let sql = format!(
            "INSERT INTO job_frames (job_id, frame, ordinal, scene_file, width, height, \
             first_idx, buckets, camera) VALUES {}",
            super::values_list(chunk.len(), 9, "")
        );
        let mut query = sqlx::query(&sql);
        for f in chunk {
            query = query
                .bind(job_id)
                .bind(f.frame)
                .bind(ordinal)
                .bind(f.scene_file.as_str())
                .bind(f.width)
                .bind(f.height)
                .bind(first_idx)
                .bind(f.buckets)
                .bind(f.camera.clone());
            ordinal += 1;
            first_idx += f.buckets;
        }
        query.execute(&mut *conn).await?;
    }
    Ok(())
}

/// The frame number of every bucket index of a new sequence, in order.
pub(super) fn bucket_frames(frames: &[NewFrame]) -> Vec<i64> {
    frames
        .iter()
        .flat_map(|f| std::iter::repeat_n(f.frame, f.buckets.max(0) as usize))
        .collect()
}

impl Store {
    /// Every frame of a job in frame order (empty for a one-image job).
    pub async fn frames_of(&self, job_id: &str) -> StoreResult<Vec<FrameRecord>> {
        self.frame_page(job_id, 0, i64::MAX).await
    }

    /// Up to `limit` frames of a job from position `from` (0-based) on.
    pub async fn frame_page(
        &self,
        job_id: &str,
        from: i64,
        limit: i64,
    ) -> StoreResult<Vec<FrameRecord>> {
        let sql = format!(
            "SELECT {FRAME_COLUMNS} FROM job_frames WHERE job_id = $1 AND ordinal >= $2 \
             ORDER BY ordinal LIMIT $3"
        );
        let rows = sqlx::query(&sql)
            .bind(job_id)
            .bind(from)
            .bind(limit)
            .fetch_all(self.pool())
            .await?;
        rows.iter().map(frame_from_row).collect()
    }

    /// One frame of a job by its number.
    pub async fn frame(&self, job_id: &str, frame: i64) -> StoreResult<Option<FrameRecord>> {
        let sql =
            format!("SELECT {FRAME_COLUMNS} FROM job_frames WHERE job_id = $1 AND frame = $2");
        let row = sqlx::query(&sql)
            .bind(job_id)
            .bind(frame)
            .fetch_optional(self.pool())
            .await?;
        row.as_ref().map(frame_from_row).transpose()
    }

    /// The buckets of one frame, in bucket order.
    pub async fn buckets_of_frame(
        &self,
        job_id: &str,
        frame: &FrameRecord,
    ) -> StoreResult<Vec<BucketRecord>> {
        let range = (frame.first_idx, frame.first_idx + frame.buckets);
        self.buckets_where(job_id, Some(range)).await
    }

    /// The stored tiles (database storage) of bucket indexes `from..to`.
    pub async fn tiles_between(
        &self,
        job_id: &str,
        from: i64,
        to: i64,
    ) -> StoreResult<Vec<(i64, Vec<u8>)>> {
        let rows = sqlx::query(
            "SELECT idx, data FROM tiles WHERE job_id = $1 AND idx >= $2 AND idx < $3 ORDER BY idx",
        )
        .bind(job_id)
        .bind(from)
        .bind(to)
        .fetch_all(self.pool())
        .await?;
        rows.iter()
            .map(|r| Ok((r.try_get("idx")?, r.try_get("data")?)))
            .collect()
    }

    /// Claims the assembly of a frame whose buckets are all done: one
    /// process wins until `expires`.
    pub async fn claim_frame_assembly(
        &self,
        job_id: &str,
        frame: i64,
        owner: &str,
        now: i64,
        expires: i64,
    ) -> StoreResult<bool> {
        Ok(sqlx::query(
            "UPDATE job_frames SET assembler = $3, assemble_expires = $4
             WHERE job_id = $1 AND frame = $2 AND status <> 'done'
               AND EXISTS (SELECT 1 FROM jobs j WHERE j.id = job_frames.job_id
                           AND j.status = 'rendering')
               AND NOT EXISTS (SELECT 1 FROM buckets b WHERE b.job_id = job_frames.job_id
                               AND b.idx >= job_frames.first_idx
                               AND b.idx < job_frames.first_idx + job_frames.buckets
                               AND b.state <> 'done')
               AND (assembler IS NULL OR assembler = $3 OR assemble_expires < $5)",
        )
        .bind(job_id)
        .bind(frame)
        .bind(owner)
        .bind(expires)
        .bind(now)
        .execute(self.pool())
        .await?
        .rows_affected()
            > 0)
    }

    /// Marks an assembled frame done (only by the process holding its
    /// claim), storing `files` (database storage) in the same transaction.
    pub async fn complete_frame(
        &self,
        job_id: &str,
        frame: i64,
        owner: &str,
        now: i64,
        files: &[(String, &Path)],
    ) -> StoreResult<bool> {
        let mut tx = self.begin_write(self.pool()).await?;
        let mine = sqlx::query(
            "UPDATE job_frames SET status = 'done', finished_at = $4, assembler = NULL,
                 assemble_expires = NULL
             WHERE job_id = $1 AND frame = $2 AND assembler = $3 AND status <> 'done'",
        )
        .bind(job_id)
        .bind(frame)
        .bind(owner)
        .bind(now)
        .execute(&mut *tx)
        .await?
        .rows_affected()
            > 0;
        if !mine {
            tx.rollback().await?;
            return Ok(false);
        }
        super::blobs::replace_files(&mut tx, job_id, files).await?;
        tx.commit().await?;
        Ok(true)
    }

    /// Frames of rendering jobs whose buckets are all done but whose images
    /// nobody is assembling (a crash or a lost claim), in job then frame order.
    pub async fn frames_awaiting_assembly(
        &self,
        owner: &str,
        now: i64,
    ) -> StoreResult<Vec<(String, i64)>> {
        let rows = sqlx::query(
            "SELECT f.job_id, f.frame FROM job_frames f JOIN jobs j ON j.id = f.job_id
             WHERE j.status = 'rendering' AND f.status <> 'done'
               AND NOT EXISTS (SELECT 1 FROM buckets b WHERE b.job_id = f.job_id
                               AND b.idx >= f.first_idx AND b.idx < f.first_idx + f.buckets
                               AND b.state <> 'done')
               AND (f.assembler IS NULL OR f.assembler = $1 OR f.assemble_expires < $2)
             ORDER BY j.priority DESC, j.created_at, f.job_id, f.ordinal",
        )
        .bind(owner)
        .bind(now)
        .fetch_all(self.pool())
        .await?;
        rows.iter()
            .map(|r| Ok((r.try_get("job_id")?, r.try_get("frame")?)))
            .collect()
    }

    /// Buckets of indexes `from..to` (one frame) not yet done.
    pub async fn open_buckets_between(&self, job_id: &str, from: i64, to: i64) -> StoreResult<i64> {
        let row = sqlx::query(
            "SELECT CAST(COUNT(*) AS BIGINT) AS n FROM buckets
             WHERE job_id = $1 AND idx >= $2 AND idx < $3 AND state <> 'done'",
        )
        .bind(job_id)
        .bind(from)
        .bind(to)
        .fetch_one(self.pool())
        .await?;
        Ok(row.try_get("n")?)
    }
}
