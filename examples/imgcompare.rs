//! Compare two renders the way the golden tests do: PSNR of the sRGB
//! encodings after a 4× box downscale. Optionally writes a side-by-side PNG
//! (A | B | 4×|A−B|) for inspection.
//!
//! cargo run --release --example imgcompare -- A.hdr B.exr [side-by-side.png]
use std::path::Path;
use sunfarm::image_io;
use sunfarm::render::Film;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    if args.len() < 3 {
        eprintln!("usage: imgcompare A B [sidebyside.png]");
        std::process::exit(2);
    }
    let a = image_io::read(Path::new(&args[1])).expect("read A");
    let b = image_io::read(Path::new(&args[2])).expect("read B");
    let full = image_io::srgb_psnr(&a, &b);
    let da = image_io::downscale_box(&a, 4);
    let db = image_io::downscale_box(&b, 4);
    let down = image_io::srgb_psnr(&da, &db);
    let mean = |f: &Film| {
        let mut s = [0.0f64; 3];
        for p in f.pixels() {
            for c in 0..3 {
                s[c] += p[c] as f64;
            }
        }
        s.map(|v| v / f.pixels().len() as f64)
    };
    println!(
        "psnr_full {full:.2} dB  psnr_4x {down:.2} dB  mean_a {:?} mean_b {:?}",
        mean(&a),
        mean(&b)
    );
    if std::env::var("TOP").is_ok() {
        // Print the pixels where the images differ most.
        let mut d: Vec<(f32, u32, u32)> = Vec::new();
        for y in 0..a.height() {
            for x in 0..a.width() {
                let (p, q) = (a.pixel(x, y), b.pixel(x, y));
                let e: f32 = (0..3)
                    .map(|c| (image_io::srgb_encode(p[c]) - image_io::srgb_encode(q[c])).abs())
                    .sum();
                d.push((e, x, y));
            }
        }
        d.sort_by(|u, v| v.0.partial_cmp(&u.0).unwrap());
        for (e, x, y) in d.iter().take(12) {
            println!(
                "({x},{y}) err {e:.3} a {:?} b {:?}",
                a.pixel(*x, *y),
                b.pixel(*x, *y)
            );
        }
    }
    if let Some(out) = args.get(3) {
        let (w, h) = (a.width(), a.height());
        let mut px = vec![[0.0f32; 4]; (3 * w * h) as usize];
        for y in 0..h {
            for x in 0..w {
                let p = a.pixel(x, y);
                let q = b.pixel(x, y);
                let i = (y * 3 * w + x) as usize;
                px[i] = [p[0], p[1], p[2], 1.0];
                px[i + w as usize] = [q[0], q[1], q[2], 1.0];
                // Red: A brighter, green: B brighter (luminance of sRGB values, ×4).
                let l =
                    |v: [f32; 4]| (0..3).map(|c| image_io::srgb_encode(v[c])).sum::<f32>() / 3.0;
                let e = (l(p) - l(q)) * 4.0;
                let d = [e.max(0.0), (-e).max(0.0), 0.0].map(image_io::srgb_decode);
                px[i + 2 * w as usize] = [d[0], d[1], d[2], 1.0];
            }
        }
        let zoom: u32 = std::env::var("ZOOM")
            .ok()
            .and_then(|z| z.parse().ok())
            .unwrap_or(1);
        let side = Film::from_pixels(3 * w, h, px);
        let mut big = Vec::with_capacity((9 * w * h * zoom * zoom) as usize);
        for y in 0..h * zoom {
            for x in 0..3 * w * zoom {
                big.push(side.pixel(x / zoom, y / zoom));
            }
        }
        let big = Film::from_pixels(3 * w * zoom, h * zoom, big);
        image_io::write_srgb_opaque(&big, Path::new(out)).unwrap();
    }
}
