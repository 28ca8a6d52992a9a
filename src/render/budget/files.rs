//! Sizes of referenced files without loading them: a mesh's triangle and
//! vertex counts from its header (`.ra3`, binary `.stl`) or from a streaming
//! line count (`.obj`), in a fixed buffer whatever the file's size.
use std::io::Read;
use std::path::Path;

/// The file's length in bytes, 0 when it cannot be read.
pub fn file_len(p: &Path) -> u64 {
    std::fs::metadata(p).map_or(0, |m| m.len())
}

/// (triangles, vertices) of a mesh file as `filemesh::load` would build it;
/// (0, 0) for a file that cannot be read (the build then reports it).
pub fn mesh_counts(p: &Path, ext: &str) -> (u64, u64) {
    let Ok(mut f) = std::fs::File::open(p) else {
        return (0, 0);
    };
    // A header may claim more than the file holds; the loader refuses
    // that as truncated, so only what is there counts.
    let len = file_len(p);
    match ext {
        "ra3" => {
            let mut h = [0u8; 8];
            if f.read_exact(&mut h).is_err() {
                return (0, 0);
            }
            let nv = u32::from_le_bytes([h[0], h[1], h[2], h[3]]);
            let nt = u32::from_le_bytes([h[4], h[5], h[6], h[7]]);
            let (nv, nt) = (u64::from(nv), u64::from(nt));
            let room = len.saturating_sub(8) / 12;
            (nt.min(room), nv.min(room))
        }
        "stl" => {
            let mut h = [0u8; 84];
            if f.read_exact(&mut h).is_err() {
                return (0, 0);
            }
            let n = u64::from(u32::from_le_bytes([h[80], h[81], h[82], h[83]]));
            let n = n.min(len.saturating_sub(84) / 50);
            // Three unshared vertices per facet (smoothing welds them later).
            (n, n.saturating_mul(3))
        }
        "obj" => obj_counts(f),
        _ => (0, 0),
    }
}

/// Count `v…` lines and the triangles of `f` lines (a quad is two) in one
/// pass over the bytes, 64 KiB at a time.
fn obj_counts(mut f: impl Read) -> (u64, u64) {
    let mut buf = vec![0u8; 1 << 16];
    let (mut tris, mut verts) = (0u64, 0u64);
    // State of the current line: its first byte, the number of
    // whitespace-separated fields so far, whether inside a field.
    let (mut first, mut fields, mut in_field) = (None::<u8>, 0u32, false);
    let mut end_line = |first: Option<u8>, fields: u32| match first {
        Some(b'v') => verts += 1,
        Some(b'f') if fields == 5 => tris += 2,
        Some(b'f') => tris += 1,
        _ => {}
    };
    loop {
        let n = match f.read(&mut buf) {
            Ok(0) | Err(_) => break,
            Ok(n) => n,
        };
        for &b in &buf[..n] {
            if b == b'\n' {
                end_line(first, fields);
                (first, fields, in_field) = (None, 0, false);
                continue;
            }
            if first.is_none() {
                first = Some(b);
            }
            let space = b == b' ' || b == b'\t' || b == b'\r';
            if !space && !in_field {
                fields = fields.saturating_add(1);
            }
            in_field = !space;
        }
    }
    end_line(first, fields);
    (tris, verts)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn obj_lines_are_counted_like_the_loader() {
        let text = b"# c\nv 0 0 0\nv 1 0 0\r\nv 0 1 0\nv 1 1 0\nf 1 2 3\nf 1 2 4 3\nf 2 3 4";
        assert_eq!(obj_counts(&text[..]), (4, 4));
    }
}
