//! Throwaway PostgreSQL databases for tests and benchmarks: each gets a
//! fresh `sunfarm_test_<random>` database on a server, dropped again when the
//! handle goes.
use sqlx::postgres::PgConnection;
use sqlx::{Connection, Executor};

/// Base URL of the server to create test databases on: the environment
/// variable `SUNFARM_TEST_POSTGRES_URL`, else the local default.
pub fn server_url() -> String {
    std::env::var("SUNFARM_TEST_POSTGRES_URL")
        .unwrap_or_else(|_| "postgres://postgres@127.0.0.1:5432/postgres".to_string())
}

/// A database that exists until this is dropped.
#[derive(Debug)]
pub struct TempDatabase {
    server: String,
    name: String,
    url: String,
}

/// `url` with its database name replaced by `name`.
fn with_database(url: &str, name: &str) -> String {
    let (base, query) = match url.split_once('?') {
        Some((b, q)) => (b, Some(q)),
        None => (url, None),
    };
    // postgres://user@host:port[/db]
    let after_scheme = base.find("://").map_or(0, |i| i + 3);
    let root = match base[after_scheme..].find('/') {
        Some(slash) => &base[..after_scheme + slash],
        None => base,
    };
    match query {
        Some(q) => format!("{root}/{name}?{q}"),
        None => format!("{root}/{name}"),
    }
}

impl TempDatabase {
    /// Creates a fresh database on [`server_url`].
    pub async fn create() -> Result<TempDatabase, sqlx::Error> {
        TempDatabase::create_on(&server_url()).await
    }

    pub async fn create_on(server: &str) -> Result<TempDatabase, sqlx::Error> {
        let name = format!("sunfarm_test_{}", uuid::Uuid::now_v7().simple());
        let mut conn = PgConnection::connect(server).await?;
        conn.execute(format!("CREATE DATABASE {name}").as_str())
            .await?;
        conn.close().await?;
        Ok(TempDatabase {
            url: with_database(server, &name),
            server: server.to_string(),
            name,
        })
    }

    /// URL of the database.
    pub fn url(&self) -> &str {
        &self.url
    }
}

impl Drop for TempDatabase {
    fn drop(&mut self) {
        let server = self.server.clone();
        let sql = format!("DROP DATABASE IF EXISTS {} WITH (FORCE)", self.name);
        // Drop may run inside an async runtime: do the blocking work on a
        // thread of its own.
        let dropped = std::thread::spawn(move || {
            let rt = tokio::runtime::Builder::new_current_thread()
                .enable_all()
                .build()?;
            rt.block_on(async {
                let mut conn = PgConnection::connect(&server).await?;
                conn.execute(sql.as_str()).await?;
                conn.close().await
            })
            .map_err(std::io::Error::other)
        })
        .join();
        if !matches!(dropped, Ok(Ok(()))) {
            eprintln!("warning: could not drop test database {}", self.name);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::with_database;

    #[test]
    fn replaces_the_database_name() {
        assert_eq!(
            with_database("postgres://u@h:5432/postgres", "x"),
            "postgres://u@h:5432/x"
        );
        assert_eq!(with_database("postgres://u@h", "x"), "postgres://u@h/x");
        assert_eq!(
            with_database("postgres://u@h/db?sslmode=disable", "x"),
            "postgres://u@h/x?sslmode=disable"
        );
    }
}
