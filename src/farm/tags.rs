//! Worker tags and the tags a job requires: a job's buckets are claimed
//! only by workers that have every tag it requires.
//!
//! Stored as `,a,b,` (sorted, deduplicated, each tag between commas; `''`
//! for none), which lets the claim statement test "has all of them" with
//! nested `REPLACE`s, portable to SQLite and PostgreSQL (see
//! [`crate::store::Store::claim_bucket`]).

/// Most tags on one worker or job.
pub const MAX_TAGS: usize = 16;
/// Longest tag, in bytes.
pub const MAX_TAG_LEN: usize = 32;

/// A refused tag list.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
pub enum TagError {
    #[error("at most {MAX_TAGS} tags, got {0}")]
    TooMany(usize),
    #[error("tag {0:?} is longer than {MAX_TAG_LEN} bytes")]
    TooLong(String),
    #[error("tag {0:?}: use letters, digits, '-', '_' and '.' only")]
    BadChar(String),
}

/// A validated, sorted, deduplicated set of tags.
#[derive(Clone, Debug, Default, PartialEq, Eq)]
pub struct Tags(Vec<String>);

impl Tags {
    /// Parses `a,b` (spaces around tags are trimmed; empty items ignored).
    pub fn parse(list: &str) -> Result<Tags, TagError> {
        // Bounded before splitting: a huge input is refused without work.
        if list.len() > MAX_TAGS * (MAX_TAG_LEN + 2) {
            return Err(TagError::TooMany(list.split(',').take(10_000).count()));
        }
        Tags::from_items(list.split(','))
    }

    pub fn from_items<'a>(items: impl IntoIterator<Item = &'a str>) -> Result<Tags, TagError> {
        let mut tags: Vec<String> = Vec::new();
        for item in items {
            let tag = item.trim();
            if tag.is_empty() {
                continue;
            }
            if tag.len() > MAX_TAG_LEN {
                let shown: String = tag.chars().take(MAX_TAG_LEN).collect();
                return Err(TagError::TooLong(shown));
            }
            if !tag
                .bytes()
                .all(|b| b.is_ascii_alphanumeric() || matches!(b, b'-' | b'_' | b'.'))
            {
                let shown: String = tag.chars().take(MAX_TAG_LEN).collect();
                return Err(TagError::BadChar(shown));
            }
            tags.push(tag.to_string());
        }
        tags.sort();
        tags.dedup();
        if tags.len() > MAX_TAGS {
            return Err(TagError::TooMany(tags.len()));
        }
        Ok(Tags(tags))
    }

    /// The stored form, `,a,b,` or `''`.
    pub fn stored(&self) -> String {
        if self.0.is_empty() {
            String::new()
        } else {
            format!(",{},", self.0.join(","))
        }
    }

    /// From the stored form (anything unexpected is skipped).
    pub fn from_stored(stored: &str) -> Tags {
        Tags(
            stored
                .split(',')
                .filter(|t| !t.is_empty())
                .map(str::to_string)
                .collect(),
        )
    }

    pub fn is_empty(&self) -> bool {
        self.0.is_empty()
    }

    pub fn as_slice(&self) -> &[String] {
        &self.0
    }

    /// Whether every tag of `required` is here.
    pub fn covers(&self, required: &Tags) -> bool {
        required.0.iter().all(|t| self.0.binary_search(t).is_ok())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tags_parse_sorted_and_bounded() {
        let t = Tags::parse(" gpu, linux ,gpu,,").unwrap();
        assert_eq!(t.as_slice(), ["gpu", "linux"]);
        assert_eq!(t.stored(), ",gpu,linux,");
        assert_eq!(Tags::from_stored(&t.stored()), t);
        assert_eq!(Tags::parse("").unwrap().stored(), "");
        assert!(matches!(Tags::parse("a,b c"), Err(TagError::BadChar(_))));
        assert!(matches!(Tags::parse("a%"), Err(TagError::BadChar(_))));
        assert!(matches!(
            Tags::parse(&"x".repeat(33)),
            Err(TagError::TooLong(_))
        ));
        let many: Vec<String> = (0..17).map(|i| format!("t{i}")).collect();
        assert!(matches!(
            Tags::parse(&many.join(",")),
            Err(TagError::TooMany(17))
        ));
        assert!(Tags::parse(&",".repeat(1_000_000)).is_err());
        let worker = Tags::parse("gpu,linux,big").unwrap();
        assert!(worker.covers(&Tags::parse("linux,gpu").unwrap()));
        assert!(worker.covers(&Tags::default()));
        assert!(!worker.covers(&Tags::parse("gpu,mac").unwrap()));
    }
}
