//! Property tests: random and mutated scenes never panic, hang or allocate
//! from a count; they parse or give an error with a position in the file.
//! Bounded (a few thousand cases) so `cargo test --release` stays quick.
use proptest::prelude::*;
use std::path::PathBuf;
use sunfarm::scene::{parse_source, ParseOptions};

const CORPUS: &[&str] = &[
    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/sunflow/bump_demo.sc")),
    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/sunflow/cornell_box_jensen.sc")),
    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/sunflow/julia.sc")),
    include_str!(concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/sunflow/sphereflake.sc")),
    include_str!(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/scenes/sunflow/legacy-0.07.2/shader_examples/include/example_array.geo.sc"
    )),
    include_str!(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/scenes/sunflow/third_party/threeflow.js/examples/renders/lights_point.sc"
    )),
    // Grammar corners the example files do not use.
    r#"image { resolution 64 48 sampler multipass aa -1 2 samples 4 contrast 0.2 filter lanczos jitter true cache false }
bucket 32 "reverse hilbert"
lightserver { direct-samples 4 max-depth 3 }
gi { type irr-cache samples 64 tolerance 0.1 spacing 0.1 2 global 1000 kd 20 0.5 }
camera { type thinlens shutter 0 1 steps 2 times 0 1 { eye 0 0 5 target 0 0 0 up 0 1 0 } transform col 1 0 0 0 0 1 0 0 0 0 1 0 0 0 4 1 fov 40 aspect 1 fdist 4 lensr 0.1 sides 5 }
shader { name u type uber diff { blackbody 3000 } spec { XYZ 0.3 0.3 0.3 } glossy 0.2 samples 2 }
shader { name sp type constant { "spectrum 400 700" 4 0 1 1 0 } }
modifier { name p type perlin function 2 size 1 scale 3 }
object { shaders 2 u None modifiers 1 p transform steps 2 times 0 1 transform { rotate 1 1 0 30 } { scalex 2 } type generic-mesh name m
 points 3 0 0 0 1 0 0 0 1 0 triangles 1 0 1 2 normals facevarying 0 0 1 0 0 1 0 0 1 uvs facevarying 0 0 1 0 0 1 face_shaders 1 }
object { noinstance type hair name h segments 1 width 0.1 points 6 0 0 0 0 1 0 }
instance { name hi geometry h transform { } shader u }
light { type meshlight name ml emit 1 1 1 radiance 2 samples 2 points 3 0 0 0 1 0 0 0 1 0 triangles 1 0 1 2 }
override u false
"#,
    "p resolutionX int 10\no ::options\np points point[] vertex 3 0 0 0 1 0 0 0 1 0\np quads int[] 4 0 1 2 2\ng q quad_mesh\np shaders str[] 1 x\ni q.i q\n",
];

/// Tokens that steer the parser into interesting places.
const VOCAB: &[&str] = &[
    "{",
    "}",
    "image",
    "resolution",
    "camera",
    "type",
    "pinhole",
    "thinlens",
    "steps",
    "times",
    "transform",
    "row",
    "col",
    "eye",
    "target",
    "up",
    "shader",
    "name",
    "diffuse",
    "diff",
    "phong",
    "uber",
    "glass",
    "object",
    "shaders",
    "noinstance",
    "generic-mesh",
    "points",
    "triangles",
    "normals",
    "uvs",
    "vertex",
    "facevarying",
    "none",
    "face_shaders",
    "mesh",
    "v",
    "t",
    "sphere",
    "c",
    "r",
    "hair",
    "segments",
    "width",
    "light",
    "meshlight",
    "emit",
    "sunsky",
    "include",
    "texture",
    "instance",
    "geometry",
    "gi",
    "igi",
    "photons",
    "caustics",
    "/*",
    "*/",
    "\"",
    "%",
    "#",
    "0",
    "1",
    "-1",
    "2000000000",
    "99999999999",
    "1e39",
    "NaN",
    "0x1p3",
    "1.5f",
    "\"sRGB nonlinear\"",
    "blackbody",
    "\"spectrum 400 700\"",
    "..\\..\\x.sc",
    "/etc/passwd",
    "janino",
    "<code>",
    "\r",
    "\n",
    "\r\n",
    "p",
    "g",
    "i",
    "s",
    "float[]",
    "int[]",
    "point[]",
    "matrix",
    "quad_mesh",
    "box",
    "options",
    "parameter",
];

fn root() -> PathBuf {
    std::env::temp_dir().join("sunfarm-scene-fuzz-empty")
}

fn check(bytes: &[u8], name: &str) {
    let opts = ParseOptions {
        require_files: false,
    };
    match parse_source(&root(), name, bytes, &opts) {
        Ok(scene) => {
            for i in &scene.instances {
                assert!(i.geometry < scene.geometries.len());
            }
        }
        Err(e) => {
            assert!(!e.message.is_empty());
            // Errors point inside the file (or just past its end).
            assert!(e.line as usize <= bytes.len() + 2, "{e}");
        }
    }
}

fn mutate(base: &[u8], edits: &[(usize, u8, usize)]) -> Vec<u8> {
    let mut v = base.to_vec();
    for &(at, kind, word) in edits {
        if v.is_empty() {
            break;
        }
        let at = at % v.len();
        let w = VOCAB[word % VOCAB.len()].as_bytes();
        match kind % 6 {
            0 => v[at] = v[at].wrapping_add(word as u8 | 1),
            1 => {
                v.remove(at);
            }
            2 => v
                .splice(at..at, [b' '].iter().chain(w).chain(b" ").copied())
                .for_each(drop),
            3 => v.truncate(at),
            4 => {
                // Replace the token at `at` with a vocabulary word.
                let s = v[..at]
                    .iter()
                    .rposition(|c| c.is_ascii_whitespace())
                    .map_or(0, |i| i + 1);
                let e = v[at..]
                    .iter()
                    .position(|c| c.is_ascii_whitespace())
                    .map_or(v.len(), |i| at + i);
                v.splice(s..e, w.iter().copied()).for_each(drop);
            }
            _ => {
                let n = (word % 64).min(v.len() - at);
                let chunk: Vec<u8> = v[at..at + n].to_vec();
                v.splice(at..at, chunk).for_each(drop);
            }
        }
    }
    v
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 4000, failure_persistence: None, ..ProptestConfig::default() })]

    #[test]
    fn mutated_scenes_never_panic(which in 0..CORPUS.len(), edits in prop::collection::vec((any::<usize>(), any::<u8>(), any::<usize>()), 1..8)) {
        let bytes = mutate(CORPUS[which].as_bytes(), &edits);
        let name = if CORPUS[which].starts_with("p ") { "f.sca" } else { "f.sc" };
        check(&bytes, name);
    }

    #[test]
    fn token_soup_never_panics(words in prop::collection::vec(0..VOCAB.len(), 0..120), sca in any::<bool>()) {
        let text = words.iter().map(|&w| VOCAB[w]).collect::<Vec<_>>().join(" ");
        check(text.as_bytes(), if sca { "f.sca" } else { "f.sc" });
    }

    #[test]
    fn random_bytes_never_panic(bytes in prop::collection::vec(any::<u8>(), 0..400)) {
        check(&bytes, "f.sc");
        check(&bytes, "f.sca");
    }
}

#[test]
fn corpus_parses_unmutated() {
    for (k, text) in CORPUS.iter().enumerate() {
        let name = if text.starts_with("p ") {
            "f.sca"
        } else {
            "f.sc"
        };
        // Textures of the corpus are absent here; allow that.
        parse_source(
            &root(),
            name,
            text.as_bytes(),
            &ParseOptions {
                require_files: false,
            },
        )
        .unwrap_or_else(|e| panic!("corpus {k}: {e}"));
    }
}
