//! Golden-image helper: `golden downscale IN OUT [K]` box-downscales a
//! reference render by K (default 4) and writes it (the extension picks the
//! format). Used by `tests/golden/make.sh`. `golden psnr A B [K]` prints
//! the sRGB PSNR of two same-size images after a K× (default 4) box
//! downscale, as the golden tests measure it.
use std::path::Path;
use sunfarm::image_io;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    match args.get(1).map(String::as_str) {
        Some("downscale") if args.len() >= 4 => {
            let k: u32 = args.get(4).map(|s| s.parse().expect("K")).unwrap_or(4);
            let img = image_io::read(Path::new(&args[2])).expect("read input");
            let small = image_io::downscale_box(&img, k);
            image_io::write(&small, Path::new(&args[3])).expect("write output");
        }
        Some("psnr") if args.len() >= 4 => {
            let k: u32 = args.get(4).map(|s| s.parse().expect("K")).unwrap_or(4);
            let a = image_io::read(Path::new(&args[2])).expect("read A");
            let b = image_io::read(Path::new(&args[3])).expect("read B");
            let (a, b) = (
                image_io::downscale_box(&a, k),
                image_io::downscale_box(&b, k),
            );
            println!("{:.2}", image_io::srgb_psnr(&a, &b));
        }
        _ => {
            eprintln!("usage: golden downscale IN OUT [K] | golden psnr A B [K]");
            std::process::exit(2);
        }
    }
}
