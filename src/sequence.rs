//! Frame sequences: a file name pattern (`shot.####.sc`, `frames/f_%04d.sc`)
//! and a frame set (`1-240`, `1-240x2`, `1,5,10-20`). Pure text handling,
//! shared by the farm's submit path and the CLI; every input is bounded
//! before anything is expanded, so a short spec cannot ask for a billion
//! frames and a long one is refused before it is parsed.
use std::collections::BTreeSet;

/// Longest frame spec, in bytes.
pub const MAX_SPEC_BYTES: usize = 4096;
/// Highest frame number (nine digits).
pub const MAX_FRAME: i64 = 999_999_999;
/// Widest zero padding of a pattern.
pub const MAX_PAD: usize = 9;

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FrameSpecError {
    #[error("the frame set is empty")]
    Empty,
    #[error("the frame set is longer than {MAX_SPEC_BYTES} bytes")]
    TooLong,
    #[error("frame set item {item:?}: {why}")]
    Malformed { item: String, why: &'static str },
    /// More frames than the server allows (422, not 400).
    #[error("the frame set has {count} frames; this server renders at most {max} per job (--max-frames)")]
    TooMany { count: u64, max: u64 },
}

#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum FramePatternError {
    #[error("frame pattern {pattern:?}: {why}")]
    Invalid { pattern: String, why: &'static str },
}

/// Parses a frame set into ascending, distinct frame numbers. Items are
/// `N`, `A-B` (inclusive) and `A-BxS` (every S-th from A), separated by
/// commas; spaces around items are ignored. Fails with
/// [`FrameSpecError::TooMany`] as soon as the items add up to more than
/// `max_frames`, before expanding them.
pub fn parse_frames(spec: &str, max_frames: u64) -> Result<Vec<i64>, FrameSpecError> {
    if spec.len() > MAX_SPEC_BYTES {
        return Err(FrameSpecError::TooLong);
    }
    if spec.trim().is_empty() {
        return Err(FrameSpecError::Empty);
    }
    let mut ranges = Vec::new();
    let mut count: u64 = 0;
    for raw in spec.split(',') {
        let item = raw.trim();
        let bad = |why| FrameSpecError::Malformed {
            item: item.chars().take(64).collect(),
            why,
        };
        if item.is_empty() {
            return Err(bad("empty item"));
        }
        let (range, step) = match item.split_once(['x', 'X']) {
            Some((r, s)) => (r, Some(s)),
            None => (item, None),
        };
        let has_range = range.contains('-');
        let (first, last) = match range.split_once('-') {
            Some((a, b)) => (number(a).ok_or_else(|| bad("not a frame number"))?, {
                number(b).ok_or_else(|| bad("not a frame number"))?
            }),
            None => {
                let n = number(range).ok_or_else(|| bad("not a frame number"))?;
                (n, n)
            }
        };
        if last < first {
            return Err(bad("the range ends before it starts"));
        }
        if step.is_some() && !has_range {
            return Err(bad("a step needs a range"));
        }
        let step = match step {
            Some(s) => number(s)
                .filter(|&s| s >= 1)
                .ok_or_else(|| bad("the step must be a whole number of at least 1"))?,
            None => 1,
        };
        count = count.saturating_add(((last - first) / step + 1) as u64);
        if count > max_frames {
            return Err(FrameSpecError::TooMany {
                count,
                max: max_frames,
            });
        }
        ranges.push((first, last, step));
    }
    let mut frames = BTreeSet::new();
    for (first, last, step) in ranges {
        let mut f = first;
        while f <= last {
            frames.insert(f);
            f += step;
        }
    }
    Ok(frames.into_iter().collect())
}

/// A non-negative frame number of at most nine digits.
fn number(s: &str) -> Option<i64> {
    let s = s.trim();
    if s.is_empty() || s.len() > 9 || !s.bytes().all(|b| b.is_ascii_digit()) {
        return None;
    }
    s.parse().ok().filter(|n| *n <= MAX_FRAME)
}

/// A file name pattern with one frame number placeholder: a run of `#`
/// (its length is the zero padding) or printf's `%d` / `%0Nd`.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct FramePattern {
    text: String,
    prefix: String,
    suffix: String,
    pad: usize,
}

impl FramePattern {
    pub fn parse(pattern: &str) -> Result<FramePattern, FramePatternError> {
        let bad = |why| {
            Err(FramePatternError::Invalid {
                pattern: pattern.chars().take(256).collect(),
                why,
            })
        };
        if pattern.is_empty() || pattern.len() > 1024 {
            return bad("empty or longer than 1024 bytes");
        }
        let hashes = pattern.find('#');
        let percent = pattern.find('%');
        let (start, end, pad) = match (hashes, percent) {
            (Some(_), Some(_)) => return bad("use either '#' or '%0Nd', not both"),
            (None, None) => return bad("no frame number placeholder ('####' or '%04d')"),
            (Some(at), None) => {
                let run = pattern[at..].bytes().take_while(|&b| b == b'#').count();
                if pattern[at + run..].contains('#') {
                    return bad("more than one run of '#'");
                }
                (at, at + run, run)
            }
            (None, Some(at)) => {
                let rest = &pattern[at + 1..];
                let digits: String = rest.chars().take_while(char::is_ascii_digit).collect();
                if !rest[digits.len()..].starts_with('d') {
                    return bad("'%' must start a '%d' or '%0Nd' placeholder");
                }
                let end = at + 1 + digits.len() + 1;
                if pattern[end..].contains('%') {
                    return bad("more than one '%' placeholder");
                }
                let pad = if digits.is_empty() {
                    1
                } else if !digits.starts_with('0') || digits.len() < 2 {
                    return bad("padding is written '%0Nd'");
                } else {
                    match digits[1..].parse::<usize>() {
                        Ok(n) if n >= 1 => n,
                        _ => return bad("padding is written '%0Nd'"),
                    }
                };
                (at, end, pad)
            }
        };
        if pad > MAX_PAD {
            return bad("the frame number is padded to more than 9 digits");
        }
        Ok(FramePattern {
            text: pattern.to_string(),
            prefix: pattern[..start].to_string(),
            suffix: pattern[end..].to_string(),
            pad,
        })
    }

    /// The file name of `frame`: zero-padded to the placeholder's width
    /// (longer numbers are written in full, as printf does).
    pub fn file(&self, frame: i64) -> String {
        format!(
            "{}{:0width$}{}",
            self.prefix,
            frame,
            self.suffix,
            width = self.pad
        )
    }

    /// The same numbering with another file extension (`shot.0001.exr` for
    /// `shot.####.sc`): the last `.ext` of the pattern replaced by `ext`.
    pub fn with_extension(&self, ext: &str) -> FramePattern {
        let mut out = self.clone();
        if let Some(dot) = out.suffix.rfind('.') {
            if !out.suffix[dot..].contains('/') {
                out.suffix.truncate(dot);
            }
        }
        out.suffix.push('.');
        out.suffix.push_str(ext);
        out.text = format!("{}{}{}", out.prefix, "#".repeat(out.pad), out.suffix);
        out
    }

    /// Only the file name of each frame, without the folders of the pattern.
    pub fn base_name(&self) -> FramePattern {
        let mut out = self.clone();
        if let Some(slash) = out.prefix.rfind('/') {
            out.prefix = out.prefix[slash + 1..].to_string();
        }
        out
    }

    pub fn as_str(&self) -> &str {
        &self.text
    }
}

impl std::fmt::Display for FramePattern {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.text)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frame_sets() {
        assert_eq!(parse_frames("1-5", 100).unwrap(), vec![1, 2, 3, 4, 5]);
        assert_eq!(parse_frames("1-9x4", 100).unwrap(), vec![1, 5, 9]);
        assert_eq!(
            parse_frames(" 1, 5,10-12 ,5", 100).unwrap(),
            vec![1, 5, 10, 11, 12]
        );
        assert_eq!(parse_frames("0", 100).unwrap(), vec![0]);
        assert_eq!(parse_frames("7-7", 100).unwrap(), vec![7]);
        for bad in [
            "",
            " ",
            ",",
            "1,",
            "a",
            "1-",
            "-1",
            "5-1",
            "1-5x0",
            "1x2",
            "1-5x",
            "1--5",
            "1-5x2x3",
            "+1",
            "1.5",
            "1e3",
            "1000000000",
            "99999999999999999999",
        ] {
            assert!(parse_frames(bad, 100).is_err(), "{bad:?} accepted");
        }
        assert_eq!(
            parse_frames("1-10001", 10_000),
            Err(FrameSpecError::TooMany {
                count: 10_001,
                max: 10_000
            })
        );
        // Refused before expanding: a billion frames answer at once.
        assert!(matches!(
            parse_frames("0-999999999", 10_000),
            Err(FrameSpecError::TooMany { .. })
        ));
        let many = vec!["1"; 3000].join(",");
        assert_eq!(parse_frames(&many, 10), Err(FrameSpecError::TooLong));
        let repeated = vec!["1-9"; 400].join(",");
        assert!(matches!(
            parse_frames(&repeated, 3000),
            Err(FrameSpecError::TooMany { .. })
        ));
    }

    #[test]
    fn patterns() {
        let p = FramePattern::parse("shot.####.sc").unwrap();
        assert_eq!(p.file(7), "shot.0007.sc");
        assert_eq!(p.file(123456), "shot.123456.sc");
        assert_eq!(p.with_extension("exr").file(12), "shot.0012.exr");
        let p = FramePattern::parse("frames/f_%04d.sc").unwrap();
        assert_eq!(p.file(3), "frames/f_0003.sc");
        assert_eq!(p.base_name().with_extension("png").file(3), "f_0003.png");
        assert_eq!(FramePattern::parse("a%d.sc").unwrap().file(42), "a42.sc");
        assert_eq!(FramePattern::parse("#.sc").unwrap().file(5), "5.sc");
        for bad in [
            "",
            "shot.sc",
            "a##b##.sc",
            "a%04d%d.sc",
            "a#%d",
            "a%4d.sc",
            "a%0d.sc",
            "a%s.sc",
            "a%",
            "##########.sc",
            "a%010d.sc",
        ] {
            assert!(FramePattern::parse(bad).is_err(), "{bad:?} accepted");
        }
    }
}
