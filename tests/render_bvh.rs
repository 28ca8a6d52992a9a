//! BVH build time on degenerate input: copies of one face, faces with NaN
//! or infinite vertices, zero-area faces and distinct faces that share one
//! bounding box used to make obvhs's PLOC build quadratic (120,000 copies
//! of a face: more than ten minutes). Each mesh here must build in under
//! 2 s (a generous bound; measured times are printed), and faces that
//! cannot be hit must not change what the rest of a mesh looks like.
use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};
use sunfarm::render::{build, BuildOptions, BuiltScene};
use sunfarm::scene::{parse_source, ParseOptions};

const BUILD_BOUND: Duration = Duration::from_secs(2);

/// A scene showing `mesh.obj` (written into `dir`) from above.
fn scene_with_obj(dir: &Path, obj: &str) -> BuiltScene {
    std::fs::write(dir.join("mesh.obj"), obj).unwrap();
    let text = "image {\n resolution 64 48\n aa 0 0\n filter box\n}\n\
        camera {\n type pinhole\n eye 0.5 -2 3\n target 0.5 0.5 0\n up 0 0 1\n fov 45\n aspect 1.3333\n}\n\
        light {\n type point\n color 1 1 1\n power 50\n p 0.5 -1 4\n}\n\
        shader {\n name s\n type diffuse\n diff 0.7 0.7 0.7\n}\n\
        object {\n shader s\n type file-mesh\n name m\n filename mesh.obj\n}\n";
    let s = parse_source(dir, "bvh.sc", text.as_bytes(), &ParseOptions::default()).expect("parse");
    build(&s, &BuildOptions::default()).expect("build")
}

fn timed_build(what: &str, obj: &str) -> (BuiltScene, Duration) {
    let dir = tempfile::tempdir().unwrap();
    let t0 = Instant::now();
    let b = scene_with_obj(dir.path(), obj);
    let t = t0.elapsed();
    eprintln!("{what}: built in {t:?}");
    assert!(t < BUILD_BOUND, "{what}: build took {t:?}");
    (b, t)
}

/// `n` faces over vertices `v`, each face from `face(i)` (1-based indices).
fn obj(v: &[[f32; 3]], n: usize, face: impl Fn(usize) -> [usize; 3]) -> String {
    let mut s = String::new();
    for p in v {
        writeln!(s, "v {} {} {}", p[0], p[1], p[2]).unwrap();
    }
    for i in 0..n {
        let [a, b, c] = face(i);
        writeln!(s, "f {a} {b} {c}").unwrap();
    }
    s
}

const TRI: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

#[test]
fn copies_of_one_face_build_fast() {
    for n in [5_000, 20_000, 120_000] {
        let (b, _) = timed_build(
            &format!("{n} identical faces"),
            &obj(&TRI, n, |_| [1, 2, 3]),
        );
        // The copies still count as the mesh's triangles.
        assert_eq!(b.triangle_count(), n as u64);
    }
    // The same face through distinct vertices, from every starting corner.
    let mut v = Vec::new();
    for _ in 0..40_000 {
        v.extend_from_slice(&TRI);
    }
    let text = obj(&v, 120_000, |i| {
        let k = 3 * (i / 3) + 1;
        [[k, k + 1, k + 2], [k + 1, k + 2, k], [k + 2, k, k + 1]][i % 3]
    });
    timed_build("120000 identical faces, separate vertices", &text);
}

#[test]
fn faces_with_nan_or_infinite_vertices_and_zero_area_faces_build_fast() {
    let bad = [
        [f32::NAN, 0.0, 0.0],
        [0.0, f32::INFINITY, 1.0],
        [1.0, 1.0, 0.0],
    ];
    let mut v = TRI.to_vec();
    v.extend_from_slice(&bad);
    timed_build(
        "120000 faces with NaN/inf vertices",
        &obj(&v, 120_000, |i| [4 + i % 2, 1 + i % 3, 6]),
    );
    // Zero area: repeated vertices, and collinear ones.
    let line = [[0.0, 0.0, 0.0], [0.5, 0.5, 0.0], [1.0, 1.0, 0.0]];
    timed_build(
        "120000 zero-area faces",
        &obj(&line, 120_000, |i| [[1, 1, 2], [1, 2, 3], [3, 3, 3]][i % 3]),
    );
}

#[test]
fn distinct_faces_sharing_one_bounding_box_build_fast() {
    // Every face spans the unit cube's diagonal; the third vertex moves
    // inside the cube, so no two faces are equal but all boxes are.
    let n = 120_000;
    let mut s = String::from("v 0 0 0\nv 1 1 1\n");
    for i in 0..n {
        let t = (i as f32 + 0.5) / n as f32;
        writeln!(s, "v {t} {} 0.5", 1.0 - t).unwrap();
    }
    for i in 0..n {
        writeln!(s, "f 1 2 {}", i + 3).unwrap();
    }
    timed_build("120000 distinct faces, one bounding box", &s);
}

#[test]
fn faces_that_cannot_be_hit_change_no_pixel() {
    // A 30x30 grid of quads, then copies of its faces, NaN faces and
    // zero-area faces: the picture must stay the same.
    let n = 30;
    let mut v = Vec::new();
    for y in 0..=n {
        for x in 0..=n {
            let (fx, fy) = (x as f32 / n as f32, y as f32 / n as f32);
            v.push([fx, fy, 0.1 * (7.0 * fx).sin() * (5.0 * fy).cos()]);
        }
    }
    let at = |x: usize, y: usize| y * (n + 1) + x + 1;
    let mut faces = Vec::new();
    for y in 0..n {
        for x in 0..n {
            faces.push([at(x, y), at(x + 1, y), at(x + 1, y + 1)]);
            faces.push([at(x, y), at(x + 1, y + 1), at(x, y + 1)]);
        }
    }
    let clean = obj(&v, faces.len(), |i| faces[i]);
    let mut junk_v = v.clone();
    junk_v.push([f32::NAN, 0.0, 0.0]);
    let nan = junk_v.len();
    let m = faces.len();
    let junk = obj(&junk_v, 4 * m, |i| match i / m {
        0 => faces[i],
        1 => faces[i % m],
        2 => [faces[i % m][0], faces[i % m][1], nan],
        _ => [faces[i % m][0], faces[i % m][0], faces[i % m][2]],
    });
    let (a, _) = timed_build("grid", &clean);
    let (b, _) = timed_build("grid with copies, NaN and zero-area faces", &junk);
    let (fa, _) = a.render_all();
    let (fb, _) = b.render_all();
    assert!(
        fa.pixels().iter().any(|p| p[0] > 0.0),
        "the grid is in view"
    );
    assert_eq!(fa.pixels(), fb.pixels());
}
