//! The full image, assembled from tiles: linear RGBA, colour premultiplied by
//! alpha (as Sunflow's film stores it), row 0 at the top.
use super::tile::Tile;

#[derive(Clone, Debug)]
pub struct Film {
    width: u32,
    height: u32,
    pixels: Vec<[f32; 4]>,
}

impl Film {
    /// A transparent black image.
    pub fn new(width: u32, height: u32) -> Film {
        Film {
            width,
            height,
            pixels: vec![[0.0; 4]; width as usize * height as usize],
        }
    }
    pub fn from_pixels(width: u32, height: u32, pixels: Vec<[f32; 4]>) -> Film {
        assert_eq!(pixels.len(), width as usize * height as usize);
        Film {
            width,
            height,
            pixels,
        }
    }
    pub fn width(&self) -> u32 {
        self.width
    }
    pub fn height(&self) -> u32 {
        self.height
    }
    pub fn pixels(&self) -> &[[f32; 4]] {
        &self.pixels
    }
    pub fn pixel(&self, x: u32, y: u32) -> [f32; 4] {
        self.pixels[y as usize * self.width as usize + x as usize]
    }
    /// Copy a tile into place (tiles outside the image are clipped).
    pub fn put(&mut self, tile: &Tile) {
        let r = tile.rect;
        for ty in 0..r.height {
            let y = r.y0 + ty;
            if y >= self.height {
                break;
            }
            for tx in 0..r.width {
                let x = r.x0 + tx;
                if x >= self.width {
                    break;
                }
                self.pixels[y as usize * self.width as usize + x as usize] =
                    tile.pixels[(ty * r.width + tx) as usize];
            }
        }
    }
}
