//! Fidelity: our renders against Sunflow's own. Goldens are made with
//! `../shared/tools/sunflow-ref` by `tests/golden/make.sh`: Sunflow's 8-bit
//! PNG output (its HDR writer emits spurious white pixels), decoded to
//! linear, 4× box-downscaled and committed as `tests/golden/NAME.exr`. The
//! test renders the scene at the same resolution, puts it through the same
//! PNG quantisation and downscale, and requires a PSNR of the sRGB
//! encodings of at least 35 dB.
use crate::golden_suite;

const MIN_PSNR: f64 = 35.0;

#[test]
fn goldens_match_sunflow() {
    golden_suite::check_list("list.txt", MIN_PSNR);
}
