//! Malformed scenes: each gives one error with the right line and a message
//! naming what was expected and what was found. Also the sandbox rules.
use std::path::Path;
use sunfarm::scene::{parse_file, parse_source, ParseOptions, SceneError};

fn parse(src: &str) -> Result<sunfarm::scene::Scene, SceneError> {
    // A root without files: includes and textures cannot resolve.
    let root = std::env::temp_dir().join("sunfarm-scene-errors-empty");
    parse_source(&root, "bad.sc", src.as_bytes(), &ParseOptions::default())
}

const CAM: &str = "camera { type pinhole eye 0 0 5 target 0 0 0 up 0 1 0 fov 45 aspect 1 }\n";

#[test]
fn malformed_inputs() {
    // (scene, line of the error, words the message must contain)
    let cases: &[(&str, u32, &[&str])] = &[
        ("image {\n resolution 640\n}", 3, &["integer", "image height", "`}`"]),
        ("image {\n resolution 640 abc\n}", 2, &["integer", "`abc`"]),
        ("image {\n resolution -64 48\n}", 2, &["image width must be positive", "-64"]),
        ("image {\n resolution 64\n 0\n}", 3, &["image height must be positive", "found 0"]),
        ("image { aa 0 1 resolution 640 480 }", 1, &["expected `}`", "`resolution`"]),
        ("image {\n  resolution 4.0 3\n}", 2, &["integer", "`4.0`"]),
        ("image {\n sampler fancy\n}", 2, &["unknown sampler", "`fancy`"]),
        ("image {\n resolution 1 1\n", 3, &["expected `}`", "end of file"]),
        ("background {\n color { \"sRGB  nonlinear\" 1 1 1 }\n}", 2, &["unknown colour space", "sRGB  nonlinear"]),
        ("background {\n color { XYZ 1 1 }\n}", 2, &["number", "`}`"]),
        ("background { color { \"spectrum 400\" 2 1 1 } }", 1, &["spectrum <min nm> <max nm>"]),
        ("background { color {\n \"spectrum 400 700\" 1 1 } }", 2, &["at least 2 samples"]),
        ("background { color { blackbody -5 } }", 1, &["blackbody temperature must be positive"]),
        ("background { color 1 NaN 1 }", 1, &["finite number", "`NaN`"]),
        ("background { color 1 1e39 1 }", 1, &["finite number"]),
        ("bucket 32", 1, &["bucket order", "end of file"]),
        ("photons {\n emit x\n}", 2, &["integer", "`x`"]),
        ("gi {\n type igi samples 64 sets 1 d 0.1 bias-samples 0\n}", 2, &["expected `c`", "`d`"]),
        ("gi { type path samples many }", 1, &["integer", "`many`"]),
        ("trace-depths {\n diff 1\n refr 2\n refl 3\n}", 4, &["expected `}`", "`refl`"]),
        ("camera {\n type pinhole\n eye 0 0 0\n target 0 0 -1\n up 0 1 0\n aspect 1\n}", 6, &["expected `fov`", "`aspect`"]),
        ("camera {\n type pinhole\n eye 1 1 1\n target 1 1 1\n up 0 1 0\n fov 45 aspect 1\n}", 3, &["eye equals target"]),
        ("camera {\n type pinhole\n steps 2 times 0 1\n transform { }\n eye 0 0 1\n}", 5, &["expected `{`", "`eye`"]),
        ("camera { type pinhole transform row 1 0 0 0 0 1 0 0 0 0 1 0 0 0 1 1 fov 45 aspect 1 }", 1, &["not affine"]),
        ("shader {\n name s\n type diffuse\n diff 1 1\n}", 5, &["number", "`}`"]),
        ("shader {\n name s\n type phong\n diff 1 1 1\n spec 1 1 1\n}", 6, &["number", "phong power", "`}`"]),
        ("shader {\n name s\n type janino <code>\n</code>\n}", 3, &["Java code in scenes is not supported"]),
        // Like Sunflow, the brace is taken as the file name.
        ("shader { name s type diffuse texture }", 1, &["texture `}` not found"]),
        ("shader {\n name s\n type diffuse\n texture missing.png\n}", 4, &["texture `missing.png` not found"]),
        ("shader { name s type diffuse texture /etc/passwd }", 1, &["absolute path"]),
        ("shader { name s type diffuse texture ../../secret.png }", 1, &["outside the scene folder"]),
        ("modifier {\n name m\n type bump texture t.png\n}", 3, &["not found"]),
        ("object {\n type sphere\n}", 2, &["expected `shader`, `shaders` or `noinstance`", "`type`"]),
        ("object { noinstance type generic-mesh name m\n points 99999999999 1 2 3 }", 2, &["count", "`99999999999`"]),
        ("object { noinstance type generic-mesh name m\n points 2000000000\n 1 2 3 }", 3, &["found `}`", "value 4 of 6000000000"]),
        ("object { noinstance type generic-mesh name m\n points -3 }", 2, &["non-negative", "`-3`"]),
        (
            "object { noinstance type generic-mesh name tri\n points 3 0 0 0 1 0 0 0 1 0\n triangles 1\n 0 1 3\n normals none uvs none }",
            4,
            &["object \"tri\"", "point 3", "only 3 points"],
        ),
        (
            "object { noinstance type generic-mesh name m\n points 3 0 0 0 1 0 0 0 1 0\n triangles 1 0 1 2\n normals sideways\n uvs none }",
            4,
            &["`none`, `vertex` or `facevarying`", "`sideways`"],
        ),
        (
            "object { noinstance type generic-mesh name m points 3 0 0 0 1 0 0 0 1 0 triangles 1 0 1 2\n uvs none }",
            2,
            &["expected `normals`", "`uvs`"],
        ),
        (
            "object { noinstance type generic-mesh name fs points 3 0 0 0 1 0 0 0 1 0 triangles 1 0 1 2 normals none uvs none\n face_shaders 300 }",
            2,
            &["object \"fs\"", "face shader index 300"],
        ),
        ("object {\n noinstance\n type janino-tesselatable <code>\n}", 3, &["Java code in scenes is not supported"]),
        ("object { noinstance type plane\n p 0 0 0\n q 1 1 1 }", 3, &["expected `n`", "`q`"]),
        ("object { noinstance type bezier-mesh name b\n n 5 4 points }", 2, &["bezier-mesh \"b\"", "do not form bicubic patches"]),
        ("object { shader s transform {\n translate 1 2 }\n type sphere }", 2, &["number", "translate", "`}`"]),
        ("object { shader s transform {\n rotate 0 0 0 45 } type sphere }", 2, &["axis must not be zero"]),
        ("object { shader s transform steps 0 times 0 1 type sphere }", 1, &["at least one step"]),
        ("object { shader s transform {\n translate 1 0 0\n", 3, &["transformation or `}`", "end of file"]),
        ("instance {\n name i\n geometry g\n shader s\n}", 4, &["expected `transform`", "`shader`"]),
        ("light {\n type point\n color 1 1 1\n p 0 0 0\n}", 4, &["expected `power`", "`p`"]),
        ("light {\n type spherical color 1 1 1 radiance 1 center 0 0 0 radius 1\n}", 3, &["expected `samples`", "`}`"]),
        ("light { type meshlight name l emit 1 1 1 samples 1\n points 3 0 0 0 1 0 0 0 1 0\n triangles 1\n 0 1 7 }", 4, &["object \"l\"", "point 7"]),
        ("light {\n type directional source 0 0 0 target 0 0 0 radius 1 emit 1 1 1 intensity 1 }", 2, &["source and target"]),
        ("light {\n type sunsky up 0 1 0 east 0 0 1 sundir 1 1 1\n}", 3, &["expected `turbidity`", "`}`"]),
        ("include missing.sc", 1, &["included file `missing.sc` not found"]),
        ("include /abs/path.sc", 1, &["absolute path"]),
        ("object { noinstance type hair segments 1 width 1\n points 6 1 2 3 4 5 }", 2, &["value 6 of 6", "hair points", "`}`"]),
        ("override", 1, &["shader name", "end of file"]),
    ];
    assert!(cases.len() >= 30);
    for (src, line, words) in cases {
        let e = match parse(src) {
            Ok(_) => panic!("accepted:\n{src}"),
            Err(e) => e,
        };
        assert_eq!(e.file, "bad.sc", "{src}");
        assert_eq!(e.line, *line, "wrong line for:\n{src}\n→ {e}");
        for w in *words {
            assert!(e.message.contains(w), "message lacks {w:?}:\n{src}\n→ {e}");
        }
        assert_eq!(
            e.to_string(),
            format!("bad.sc:{}:{}: {}", e.line, e.column, e.message)
        );
    }
}

#[test]
fn column_points_at_the_offending_token() {
    let e = parse("image {\n\tresolution 640 4x0\n}").unwrap_err();
    assert_eq!((e.line, e.column), (2, 17));
}

fn write(dir: &Path, rel: &str, text: &str) {
    let p = dir.join(rel);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, text).unwrap();
}

#[test]
fn errors_inside_includes_name_the_included_file() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "main.sc", &format!("{CAM}include parts/geo.sc\n"));
    write(
        d.path(),
        "parts/geo.sc",
        "shader { name a type diffuse diff 1 1 1 }\n\nobject { shader a type torus r 1 }\n",
    );
    let e = parse_file(&d.path().join("main.sc")).unwrap_err();
    assert_eq!((e.file.as_str(), e.line), ("parts/geo.sc", 3), "{e}");
    assert!(e.message.contains("torus outer radius"), "{e}");
}

#[test]
fn include_cycles_and_depth_are_errors() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "a.sc", "include b.sc\n");
    write(d.path(), "b.sc", "\ninclude a.sc\n");
    let e = parse_file(&d.path().join("a.sc")).unwrap_err();
    assert_eq!((e.file.as_str(), e.line), ("b.sc", 2), "{e}");
    assert!(e.message.contains("include cycle"), "{e}");

    // A chain of 17 nested includes is fine, 18 is too deep.
    let d = tempfile::tempdir().unwrap();
    for i in 0..=18 {
        write(
            d.path(),
            &format!("f{i}.sc"),
            &format!("include f{}.sc\n", i + 1),
        );
    }
    write(d.path(), "f17.sc", "% the end\n");
    parse_file(&d.path().join("f1.sc")).expect("16 levels of includes");
    let e = parse_file(&d.path().join("f0.sc")).unwrap_err();
    assert!(e.message.contains("deeper than 16"), "{e}");
}

#[test]
fn sandbox_rules() {
    let outer = tempfile::tempdir().unwrap();
    let root = outer.path().join("scene");
    write(&root, "tex/a.png", "not really a png");
    write(outer.path(), "secret.png", "outside");
    // `..` that stays inside the root and backslashes are fine.
    write(
        &root,
        "sub/ok.sc",
        "shader { name s type diffuse texture ..\\tex\\a.png }\n",
    );
    let s = parse_file(&root.join("sub/ok.sc")).err();
    // The root is the folder of the top-level file (`sub`), so `..` escapes it.
    assert!(s.unwrap().message.contains("outside the scene folder"));
    write(&root, "ok.sc", "include sub\\inner.sc\n");
    write(
        &root,
        "sub/inner.sc",
        "shader { name s type diffuse texture ../tex/a.png }\n",
    );
    let s = parse_file(&root.join("ok.sc")).unwrap();
    assert_eq!(
        s.files.iter().map(|f| f.as_str()).collect::<Vec<_>>(),
        ["sub/inner.sc", "tex/a.png"]
    );
    // Absolute paths and escapes.
    let abs = outer.path().join("secret.png");
    write(
        &root,
        "abs.sc",
        &format!(
            "shader {{ name s type diffuse texture \"{}\" }}\n",
            abs.display()
        ),
    );
    assert!(parse_file(&root.join("abs.sc"))
        .unwrap_err()
        .message
        .contains("absolute path"));
    write(
        &root,
        "up.sc",
        "shader { name s type diffuse texture ../secret.png }\n",
    );
    assert!(parse_file(&root.join("up.sc"))
        .unwrap_err()
        .message
        .contains("outside the scene folder"));
    write(&root, "drive.sc", "include C:\\scenes\\x.sc\n");
    assert!(parse_file(&root.join("drive.sc"))
        .unwrap_err()
        .message
        .contains("absolute path"));
    // A symbolic link that leads out of the root.
    #[cfg(unix)]
    {
        std::os::unix::fs::symlink(outer.path().join("secret.png"), root.join("tex/link.png"))
            .unwrap();
        write(
            &root,
            "link.sc",
            "shader {\n name s type diffuse texture tex/link.png }\n",
        );
        let e = parse_file(&root.join("link.sc")).unwrap_err();
        assert!(e.message.contains("symbolic link") && e.line == 2, "{e}");
    }
    // Missing files can be downgraded to warnings.
    write(
        &root,
        "missing.sc",
        "shader { name s type diffuse texture nothere.png }\n",
    );
    let opts = ParseOptions {
        require_files: false,
    };
    let s = sunfarm::scene::parse_file_with(&root.join("missing.sc"), &opts).unwrap();
    assert!(s.warnings.iter().any(|w| w.message.contains("not found")));
    assert_eq!(s.files[0].as_str(), "nothere.png");
}

#[test]
fn only_scene_files_can_be_included() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "m.ra3", "binary");
    write(d.path(), "main.sc", "include m.ra3\n");
    let e = parse_file(&d.path().join("main.sc")).unwrap_err();
    assert!(e.message.contains("only .sc and .sca"), "{e}");
}

#[test]
fn unknown_types_are_named_at_their_token() {
    // (scene, line, column of the type token, message)
    let cases: &[(&str, u32, u32, &str)] = &[
        (
            "shader {\n name s\n type phongx\n diff 1 1 1\n}",
            3,
            7,
            "unknown shader type `phongx`",
        ),
        (
            "modifier {\n name m\n type bumpy texture t.png scale 1\n}",
            3,
            7,
            "unknown modifier type `bumpy`",
        ),
        (
            "light {\n  type spot\n  color 1 1 1\n power 10\n}",
            2,
            8,
            "unknown light type `spot`",
        ),
        (
            "object {\n shader s\n type torusx\n r 1 2\n}",
            3,
            7,
            "unknown object type `torusx`",
        ),
        (
            "camera {\n type pinholex\n eye 0 0 5 target 0 0 0 up 0 1 0\n}",
            2,
            7,
            "unknown camera type `pinholex`",
        ),
        // Cut off: the file ends inside the block.
        (
            "shader { name s type phongx diff",
            1,
            22,
            "unknown shader type `phongx`",
        ),
    ];
    for (src, line, column, message) in cases {
        let e = parse(src).unwrap_err();
        assert_eq!(
            (e.file.as_str(), e.line, e.column, e.message.as_str()),
            ("bad.sc", *line, *column, *message),
            "{src}"
        );
        assert_eq!(e.to_string(), format!("bad.sc:{line}:{column}: {message}"));
    }
    // As in Sunflow, an unknown type whose block ends at once is only a
    // warning (the block is ignored).
    let s = parse(&format!(
        "{CAM}shader {{ name s type phongx }}\nlight {{ type spot }}\n"
    ))
    .unwrap();
    assert!(s.shaders.is_empty() && s.lights.is_empty());
    let shown: Vec<String> = s.warnings.iter().map(|w| w.to_string()).collect();
    assert!(
        shown.contains(
            &"bad.sc:2:22: warning: unrecognized shader type `phongx`; ignored".to_string()
        ),
        "{shown:?}"
    );
    assert!(
        shown
            .contains(&"bad.sc:3:14: warning: unrecognized light type `spot`; ignored".to_string()),
        "{shown:?}"
    );
}

#[test]
fn empty_scenes_say_so_without_a_line() {
    for src in [
        "",
        "\n\n   \n",
        "% a comment\n# another\n/* and a block */\n",
    ] {
        let e = parse(src).unwrap_err();
        assert_eq!((e.line, e.column), (0, 0), "{src:?}");
        assert!(e.message.starts_with("empty scene"), "{e}");
        assert!(e.to_string().starts_with("bad.sc: empty scene"), "{e}");
        assert!(!e.to_string().contains(":0"), "{e}");
    }
    // An empty included file is fine.
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "main.sc", &format!("{CAM}include empty.sc\n"));
    write(d.path(), "empty.sc", "% nothing yet\n");
    parse_file(&d.path().join("main.sc")).expect("an empty include is fine");
}

#[test]
fn file_errors_point_at_the_line_that_names_the_file() {
    let d = tempfile::tempdir().unwrap();
    // No such scene: no line names it, so no `:0:0` either.
    let e = parse_file(&d.path().join("nothere.sc")).unwrap_err();
    assert_eq!(e.line, 0);
    assert!(
        e.to_string().ends_with(
            "nothere.sc: cannot read scene file: No such file or directory (os error 2)"
        ),
        "{e}"
    );
    // A texture and a mesh named in an include, one missing, one unreadable:
    // the build error names the included file's line and column.
    write(d.path(), "tex/bad.png", "not a png");
    write(
        d.path(),
        "main.sc",
        &format!("{CAM}include parts/shaders.sc\nobject {{ shader s type sphere c 0 0 0 r 1 }}\n"),
    );
    write(
        d.path(),
        "parts/shaders.sc",
        "% shaders\nshader {\n  name s type diffuse\n  texture ../tex/bad.png\n}\n",
    );
    let s = parse_file(&d.path().join("main.sc")).unwrap();
    assert_eq!(
        s.named_at(&s.files[1])
            .map(|p| (p.file.as_str(), p.line, p.column)),
        Some(("parts/shaders.sc", 4, 11))
    );
    let e = sunfarm::render::build(&s, &Default::default())
        .err()
        .expect("the texture does not decode");
    let text = e.to_string();
    assert!(
        text.starts_with("parts/shaders.sc:4:11: cannot load tex/bad.png: "),
        "{text}"
    );

    // A mesh file that is missing (allowed at parse, as `check
    // --allow-missing-files` does) fails the build at its `filename` line.
    write(
        d.path(),
        "mesh.sc",
        &format!("{CAM}shader {{ name s type diffuse diff 1 1 1 }}\nobject {{\n shader s\n type file-mesh name m\n filename gone.obj\n}}\n"),
    );
    let opts = ParseOptions {
        require_files: false,
    };
    let s = sunfarm::scene::parse_file_with(&d.path().join("mesh.sc"), &opts).unwrap();
    let w = s
        .warnings
        .iter()
        .find(|w| w.message.contains("gone.obj"))
        .unwrap();
    assert_eq!((w.line, w.column), (6, 11), "{w}");
    let e = sunfarm::render::build(&s, &Default::default())
        .err()
        .expect("the mesh is missing");
    assert!(
        e.to_string()
            .starts_with("mesh.sc:6:11: cannot load gone.obj: "),
        "{e}"
    );
}

#[test]
fn binary_garbage_is_not_a_scene() {
    // Deterministic bytes with no scene keyword: every token is skipped.
    let mut x: u32 = 17;
    let garbage: Vec<u8> = (0..4096)
        .map(|_| {
            x = x.wrapping_mul(1_103_515_245).wrapping_add(12_345);
            (x >> 16) as u8
        })
        .collect();
    let root = std::env::temp_dir().join("sunfarm-scene-errors-empty");
    // `check` parses it with warnings, one of which says what it is...
    let s = parse_source(&root, "noise.sc", &garbage, &ParseOptions::default()).unwrap();
    assert!(s
        .warnings
        .iter()
        .any(|w| w.message.contains("does not look like a Sunflow scene")));
    // ...and render/submit refuse it with that message.
    let e = s.not_a_scene().expect("garbage is refused");
    assert!(e.message.contains("unrecognized tokens"), "{e}");
    // A real scene with a stray word or two is not garbage.
    let ok = format!("{CAM}junk words here\n");
    let s = parse(&ok).unwrap();
    assert!(s.not_a_scene().is_none());
    // Without a camera it is refused for rendering, only warned about here.
    let s = parse("image { resolution 4 4 }\njunk\n").unwrap();
    assert_eq!(s.not_a_scene().unwrap().message, "the scene has no camera");
}
