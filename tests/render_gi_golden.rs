//! GI fidelity: our renders of the scenes in `tests/golden/gi_list.txt`
//! (every GI engine, both global photon maps, caustics from each kind of
//! light, cornell_box_jensen.sc) against Sunflow's, made by
//! `tests/golden/make_gi.sh` the same way as `render_golden.rs`'s goldens:
//! Sunflow's 8-bit PNG, decoded to linear, 4× box-downscaled. We render at
//! the same size, put the image through the same PNG quantisation and
//! downscale, and require a PSNR of the sRGB encodings of at least 30 dB
//! (GI is noisier than direct light, and our sample patterns differ).
use crate::golden_suite;

const MIN_PSNR: f64 = 30.0;

#[test]
fn gi_goldens_match_sunflow() {
    golden_suite::check_list("gi_list.txt", MIN_PSNR);
}
