//! Which errors are momentary: worth a retry after a backoff rather than
//! failing the request or job that met them.
use super::StoreError;
use std::io;

/// Whether an I/O error on the farm's own files is likely to go away by
/// itself (space freed, descriptors released, a device back), as opposed to
/// an error that repeats on every try (a missing file, bad permissions).
pub fn is_transient_io(e: &io::Error) -> bool {
    if let Some(code) = e.raw_os_error() {
        return matches!(
            code,
            libc::ENOSPC
                | libc::EDQUOT
                | libc::EMFILE
                | libc::ENFILE
                | libc::EIO
                | libc::ENOMEM
                | libc::ENOBUFS
                | libc::EAGAIN
                | libc::EBUSY
                | libc::EINTR
                | libc::ETIMEDOUT
                | libc::EROFS
        );
    }
    use io::ErrorKind as K;
    matches!(
        e.kind(),
        K::StorageFull
            | K::QuotaExceeded
            | K::OutOfMemory
            | K::ResourceBusy
            | K::WouldBlock
            | K::Interrupted
            | K::TimedOut
            | K::ReadOnlyFilesystem
    )
}

impl StoreError {
    /// Whether the error is the database's momentary trouble (busy, locked,
    /// full, out of memory, I/O, a lost connection or an exhausted pool)
    /// rather than a fault of the request: worth retrying after a backoff.
    pub fn is_transient(&self) -> bool {
        match self {
            StoreError::Db(e) => is_transient_db(e),
            StoreError::Io(e) => is_transient_io(e),
            StoreError::Migrate(_) | StoreError::Corrupt(_) => false,
        }
    }
}

fn is_transient_db(e: &sqlx::Error) -> bool {
    match e {
        sqlx::Error::Io(e) => is_transient_io(e) || io_is_disconnect(e),
        sqlx::Error::PoolTimedOut | sqlx::Error::WorkerCrashed => true,
        sqlx::Error::Database(db) => {
            let code = db.code().unwrap_or_default();
            if db.try_downcast_ref::<sqlx::sqlite::SqliteError>().is_some() {
                // Primary result code (the low byte of the extended code).
                let primary = code.parse::<i32>().unwrap_or(0) & 0xff;
                const BUSY: i32 = 5;
                const LOCKED: i32 = 6;
                const NOMEM: i32 = 7;
                const IOERR: i32 = 10;
                const FULL: i32 = 13;
                const CANTOPEN: i32 = 14;
                return matches!(primary, BUSY | LOCKED | NOMEM | IOERR | FULL | CANTOPEN);
            }
            // PostgreSQL SQLSTATE: connection exceptions (08), insufficient
            // resources (53: disk full, out of memory, too many
            // connections), server shutting down or starting (57P0x),
            // serialization failures and deadlocks (40001, 40P01), lock
            // timeouts (55P03), system I/O errors (58).
            code.starts_with("08")
                || code.starts_with("53")
                || code.starts_with("57P0")
                || code.starts_with("58")
                || matches!(&*code, "40001" | "40P01" | "55P03")
        }
        _ => false,
    }
}

/// A connection that broke (the server went away): retried on a new one.
fn io_is_disconnect(e: &std::io::Error) -> bool {
    use std::io::ErrorKind as K;
    matches!(
        e.kind(),
        K::ConnectionRefused
            | K::ConnectionReset
            | K::ConnectionAborted
            | K::NotConnected
            | K::BrokenPipe
            | K::UnexpectedEof
            | K::HostUnreachable
            | K::NetworkUnreachable
            | K::NetworkDown
    )
}
