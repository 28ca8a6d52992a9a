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
                let d = |c: usize| {
                    (image_io::srgb_encode(p[c]) - image_io::srgb_encode(q[c])).abs() * 4.0
                };
                let d = [d(0), d(1), d(2)].map(image_io::srgb_decode);
                px[i + 2 * w as usize] = [d[0], d[1], d[2], 1.0];
            }
        }
        image_io::write_srgb_opaque(&Film::from_pixels(3 * w, h, px), Path::new(out)).unwrap();
    }
}
