//! Tile files: one finished bucket's pixels, stored durably as it finishes.
//!
//! Format (little-endian): magic `SFTILE01`, then `x y w h` as u32, then
//! `w·h` pixels of 4 f32 (linear, premultiplied RGBA, row-major). The file is
//! written under a temporary name and fsynced; [`commit`] renames it into
//! place and fsyncs the folder, so a tile file either is complete or absent.
use crate::render::{BucketRect, Tile};
use std::fs::File;
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};

const MAGIC: &[u8; 8] = b"SFTILE01";
const HEADER: usize = 8 + 16;

/// The temporary name a tile is written under before [`commit`].
pub fn temp_path(final_path: &Path) -> PathBuf {
    let mut name = final_path.as_os_str().to_owned();
    name.push(".part");
    PathBuf::from(name)
}

/// The tile file format as bytes (also the `tiles` table's values).
pub fn encode(tile: &Tile) -> io::Result<Vec<u8>> {
    let r = tile.rect;
    if tile.pixels.len() != r.pixel_count() {
        return Err(io::Error::other(format!(
            "tile has {} pixels for a {}x{} bucket",
            tile.pixels.len(),
            r.width,
            r.height
        )));
    }
    let mut out = Vec::with_capacity(HEADER + 16 * tile.pixels.len());
    out.extend_from_slice(MAGIC);
    for v in [r.x0, r.y0, r.width, r.height] {
        out.extend_from_slice(&v.to_le_bytes());
    }
    for px in &tile.pixels {
        for c in px {
            out.extend_from_slice(&c.to_le_bytes());
        }
    }
    Ok(out)
}

/// Writes `tile` to `path` and flushes it to disk. Never creates folders: a
/// job deleted while its bucket rendered makes this fail instead of
/// resurrecting the job folder.
pub fn write(path: &Path, tile: &Tile) -> io::Result<()> {
    let bytes = encode(tile)?;
    let mut file = File::create(path)?;
    file.write_all(&bytes)?;
    file.sync_all()
}

/// Moves a written tile into place durably.
pub fn commit(temp: &Path, final_path: &Path) -> io::Result<()> {
    std::fs::rename(temp, final_path)?;
    if let Some(dir) = final_path.parent() {
        File::open(dir)?.sync_all()?;
    }
    Ok(())
}

/// Reads a tile file back.
pub fn read(path: &Path) -> io::Result<Tile> {
    let mut bytes = Vec::new();
    File::open(path)?.read_to_end(&mut bytes)?;
    decode(&bytes).map_err(|what| {
        io::Error::new(
            io::ErrorKind::InvalidData,
            format!("{}: {what}", path.display()),
        )
    })
}

/// Decodes [`encode`]d bytes.
pub fn decode(bytes: &[u8]) -> Result<Tile, &'static str> {
    if bytes.len() < HEADER || &bytes[..8] != MAGIC {
        return Err("not a tile file");
    }
    let word = |i: usize| u32::from_le_bytes(bytes[8 + 4 * i..12 + 4 * i].try_into().unwrap());
    let rect = BucketRect {
        x0: word(0),
        y0: word(1),
        width: word(2),
        height: word(3),
    };
    let n = rect.pixel_count();
    if bytes.len() != HEADER + n * 16 {
        return Err("truncated tile file");
    }
    let pixels = bytes[HEADER..]
        .chunks_exact(16)
        .map(|px| {
            let f = |i: usize| f32::from_le_bytes(px[4 * i..4 * i + 4].try_into().unwrap());
            [f(0), f(1), f(2), f(3)]
        })
        .collect();
    Ok(Tile {
        rect,
        pixels,
        stats: Default::default(),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_rejects_damage() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("000003.tile");
        let tile = Tile {
            rect: BucketRect {
                x0: 32,
                y0: 16,
                width: 3,
                height: 2,
            },
            pixels: (0..6).map(|i| [i as f32, 0.5, -1.0, 1.0]).collect(),
            stats: Default::default(),
        };
        let temp = temp_path(&path);
        write(&temp, &tile).unwrap();
        assert!(!path.exists());
        commit(&temp, &path).unwrap();
        assert!(!temp.exists());
        let back = read(&path).unwrap();
        assert_eq!(back.rect, tile.rect);
        assert_eq!(back.pixels, tile.pixels);
        let bytes = encode(&tile).unwrap();
        assert_eq!(std::fs::read(&path).unwrap(), bytes);
        assert_eq!(decode(&bytes).unwrap().pixels, tile.pixels);
        assert!(decode(&bytes[..30]).is_err());

        let bytes = std::fs::read(&path).unwrap();
        std::fs::write(&path, &bytes[..bytes.len() - 4]).unwrap();
        assert!(read(&path).is_err());
        assert!(write(&dir.path().join("gone/x.tile"), &tile).is_err());
    }
}
