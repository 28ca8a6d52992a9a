//! The grammar, block by block, on small inline scenes.
use glam::{Mat4, Vec2, Vec3};
use std::path::Path;
use sunfarm::scene::*;

fn parse(src: &str) -> Scene {
    let root = std::env::temp_dir().join("sunfarm-scene-grammar-empty");
    parse_source(&root, "t.sc", src.as_bytes(), &ParseOptions::default())
        .unwrap_or_else(|e| panic!("{e}\n{src}"))
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= 1e-4 * (1.0 + a.abs().max(b.abs()))
}

fn close_m(a: Mat4, b: Mat4) -> bool {
    a.to_cols_array()
        .iter()
        .zip(b.to_cols_array())
        .all(|(x, y)| (x - y).abs() < 1e-5 * (1.0 + y.abs()))
}

fn warned(s: &Scene, words: &str) -> bool {
    s.warnings.iter().any(|w| w.message.contains(words))
}

const SH: &str = "shader { name s type diffuse diff 1 1 1 }\n";

fn only_instance(src: &str) -> (Scene, InstanceDesc) {
    let s = parse(&format!("{SH}{src}"));
    let i = s.instances.last().expect("an instance").clone();
    (s, i)
}

#[test]
fn tokenizer_rules_in_context() {
    // CR-only line endings, a comment glued to a token, a quoted name with a
    // space, an empty string (skipped), case-sensitive keywords.
    let s = parse("image {\r resolution 10 20 % a comment\r aa 0 1\r}\rshader { name \"my shader\" type \"diffuse\" diff 1 1 1 }\rImage { }\n");
    assert_eq!((s.image.width, s.image.height, s.image.aa_max), (10, 20, 1));
    assert_eq!(s.shaders[0].name, "my shader");
    assert!(warned(&s, "unrecognized token `Image`"));
    let s = parse("shader { name \"\" a#b type diffuse diff 1 1 1 }");
    assert_eq!(s.shaders[0].name, "a#b");
    // Block comments only as standalone tokens; `"#..."` starts a comment.
    let s = parse("/* image { resolution 1 1 } */ image { resolution 5 6 } \"# gone\" image { resolution 7 7 }\n");
    assert_eq!((s.image.width, s.image.height), (5, 6));
    // Booleans: true only for `true` in any case.
    assert!(parse("image { jitter TRUE }").image.jitter);
    assert!(!parse("image { jitter 1 }").image.jitter);
    assert!(!parse("image { jitter False }").image.jitter);
    // Java number forms.
    let s = parse("image { resolution 0064 +48 contrast 1.0f }");
    assert_eq!(
        (s.image.width, s.image.height, s.image.contrast),
        (64, 48, 1.0)
    );
}

#[test]
fn image_settings_are_clamped_and_merged() {
    // A size of zero or less is an error (tests/scene_errors.rs); too large is clamped.
    let s = parse("image { resolution 1 99999 aa 7 9 samples 0 contrast 3 }");
    assert_eq!(
        (
            s.image.width,
            s.image.height,
            s.image.aa_min,
            s.image.aa_max,
            s.image.samples,
            s.image.contrast
        ),
        (1, 16384, 5, 5, 1, 1.0)
    );
    let s = parse("image { aa 2 -3 }");
    assert_eq!((s.image.aa_min, s.image.aa_max), (2, 2));
    // A second block overrides only its own keys; multipass defaults to 16 samples.
    let s = parse("image { resolution 320 200 filter gaussian }\nimage { sampler multipass jitter true show-aa true cache true output x.png }");
    assert_eq!(
        (
            s.image.width,
            s.image.filter,
            s.image.sampler,
            s.image.samples
        ),
        (320, Filter::Gaussian, Sampler::Multipass, 16)
    );
    assert!(s.image.jitter && s.image.cache && warned(&s, "show-aa") && warned(&s, "output"));
    let s = parse("image { filter fuzzy }");
    assert_eq!(s.image.filter, Filter::Box);
    assert!(warned(&s, "unrecognized filter `fuzzy`"));
    // Deprecated top-level filter reads two sizes for some filters only.
    let s = parse("filter gaussian 3 3\nbucket 8 \"reverse spiral\"");
    assert_eq!(s.image.filter, Filter::Gaussian);
    assert_eq!(
        s.bucket,
        BucketSettings {
            size: 16,
            order: BucketOrder::Spiral,
            reverse: true
        }
    );
    let s = parse("filter mitchell\nbucket 1024 zigzag");
    assert_eq!(
        (s.image.filter, s.bucket.size, s.bucket.order),
        (Filter::Mitchell, 512, BucketOrder::Hilbert)
    );
    assert!(warned(&s, "zigzag"));
    let s = parse("filter catmull-rom\nimage { filter blackman-harris }");
    assert_eq!(s.image.filter, Filter::BlackmanHarris);
}

#[test]
fn global_illumination_and_photons() {
    let s = parse("gi { type irr-cache samples 512 tolerance 0.01 spacing 0.0001 5.0 global 1000000 grid 100 0.75 }");
    assert_eq!(
        s.gi,
        GiSettings::IrrCache {
            samples: 512,
            tolerance: 0.01,
            min_spacing: 0.001,
            max_spacing: 5.0,
            global: Some(GlobalPhotonMap {
                emit: 1000000,
                map: PhotonMapKind::Grid,
                gather: 100,
                radius: 0.75
            })
        }
    );
    let s = parse("gi { type fake up 0 0 1 sky 1 1 1 ground 0.1 0.1 0.1 }");
    assert!(
        matches!(s.gi, GiSettings::Fake { up, ground, .. } if up == Vec3::Z && ground == Color::gray(0.1))
    );
    let s = parse("gi { type ambocc bright 1 1 1 dark 0 0 0 samples 8 maxdist 3 }");
    assert!(matches!(s.gi, GiSettings::AmbOcc { samples: 8, max_dist, .. } if max_dist == 3.0));
    let s = parse("gi { type igi samples 8 sets 0 c 0.1 bias-samples 2 }");
    assert_eq!(
        s.gi,
        GiSettings::Igi {
            samples: 8,
            sets: 1,
            c: 0.1,
            bias_samples: 2
        }
    );
    let s = parse("gi { type path samples 4 bounces 3 }\ngi { type quantum }");
    assert_eq!(
        s.gi,
        GiSettings::Path { samples: 4 },
        "an unknown engine keeps the previous one"
    );
    assert!(warned(&s, "bounces") && warned(&s, "quantum"));
    assert_eq!(
        parse("gi { type path samples 4 }\ngi { type null }").gi,
        GiSettings::None
    );
    let s = parse("photons { emit 500 global kd 10 0.1 caustics kd 20 0.2 }");
    assert_eq!(
        (
            s.photons.emit,
            s.photons.caustics,
            s.photons.gather,
            s.photons.radius
        ),
        (500, CausticMap::Kd, 20, 0.2)
    );
    assert_eq!(
        parse("photons { caustics 10 none 5 0.5 }").photons.caustics,
        CausticMap::None
    );
}

#[test]
fn lightserver_and_trace_depths() {
    let s = parse("lightserver { direct-samples 7 max-depth 3 }\nlight { type meshlight name m emit 1 1 1 points 3 0 0 0 1 0 0 0 1 0 triangles 1 0 1 2 }");
    assert_eq!(
        s.trace_depths,
        TraceDepths {
            diffuse: 1,
            reflection: 2,
            refraction: 0
        }
    );
    assert!(
        matches!(s.lights[0].kind, LightKind::Mesh { samples: 7, radiance, .. } if radiance == Color::WHITE)
    );
    assert!(warned(&s, "`samples` not given; using 7") && warned(&s, "without `radiance`"));
    let s = parse("trace-depths { diff -1 refr 9 }");
    assert_eq!(
        s.trace_depths,
        TraceDepths {
            diffuse: 0,
            reflection: 4,
            refraction: 9
        }
    );
}

#[test]
fn colours_in_every_space() {
    let bg = |c: &str| {
        parse(&format!("background {{ color {c} }}"))
            .background
            .unwrap()
    };
    assert_eq!(bg("1.9 0.5 0"), Color::new(1.9, 0.5, 0.0));
    assert_eq!(
        bg("{ \"sRGB linear\" 1.9 0.5 0 }"),
        Color::new(1.9, 0.5, 0.0)
    );
    let c = bg("{ \"sRGB nonlinear\" 1.9 0.5 0.01 }");
    assert!(c.r == 1.0 && close(c.g, 0.21404) && close(c.b, 0.01 / 12.92));
    // D65 white in XYZ is RGB white.
    let c = bg("{ XYZ 0.95047 1.0 1.08883 }");
    assert!(
        (c.to_vec3() - Vec3::ONE).abs().max_element() < 1e-3,
        "{c:?}"
    );
    let warm = bg("{ blackbody 2000 }");
    let cool = bg("{ blackbody 9000 }");
    assert!(
        warm.r > warm.b && cool.b > cool.r && warm.g > 1e10,
        "{warm:?} {cool:?}"
    );
    // A spectrum of zeros is black; a single-band spectrum is that band's colour.
    assert_eq!(bg("{ \"spectrum 400 700\" 2 0 0 }"), Color::BLACK);
    let red = bg("{ \"spectrum 600 700\" 3 1 1 1 }");
    assert!(red.r > 0.0 && red.r > 3.0 * red.b, "{red:?}");
}

#[test]
fn transforms() {
    let (_, i) = only_instance("object { shader s transform { scalex 2 scaley 3 scalez 4 rotatez 90 translate 1 0 0 } type sphere }");
    let want = Mat4::from_translation(Vec3::X)
        * Mat4::from_rotation_z(90f32.to_radians())
        * Mat4::from_scale(Vec3::new(2.0, 3.0, 4.0));
    assert!(close_m(i.transform.first(), want));
    assert_eq!(i.name, "@sc_1::sphere_1.instance");
    // Unknown ops are skipped token by token, with warnings.
    let (s, i) =
        only_instance("object { shader s transform { shear 1 2 translate 0 1 0 } type sphere }");
    assert!(close_m(
        i.transform.first(),
        Mat4::from_translation(Vec3::Y)
    ));
    assert!(warned(&s, "unrecognized transformation `shear`"));
    // row and col are transposes; a nearly affine bottom row is accepted.
    let (_, a) = only_instance(
        "object { shader s transform row 1 0 0 5 0 1 0 6 0 0 1 7 0 0 0 1.0000001 type sphere }",
    );
    let (_, b) = only_instance(
        "object { shader s transform col 1 0 0 0 0 1 0 0 0 0 1 0 5 6 7 1 type sphere }",
    );
    assert_eq!(a.transform, b.transform);
    assert_eq!(
        a.transform.first().w_axis,
        glam::Vec4::new(5.0, 6.0, 7.0, 1.0)
    );
    let (_, r) = only_instance("object { shader s transform { rotate 0 0 2 90 } type sphere }");
    assert!(close_m(
        r.transform.first(),
        Mat4::from_rotation_z(90f32.to_radians())
    ));
    // Motion steps, with the manual's optional `transform` word.
    let (_, m) = only_instance("object { shader s transform steps 3 times 0 1 { translate 0 0 0 } transform { translate 1 0 0 } { translate 2 0 0 } type sphere }");
    match &m.transform {
        Transform::Motion { times, steps } => {
            assert_eq!((*times, steps.len()), ((0.0, 1.0), 3));
            assert!(close(m.transform.at(0.75).w_axis.x, 1.5));
            assert_eq!(m.transform.at(5.0).w_axis.x, 2.0);
        }
        t => panic!("{t:?}"),
    }
    assert!(m.transform.is_motion());
    let (_, one) =
        only_instance("object { shader s transform steps 1 times 0 1 { scaleu 2 } type sphere }");
    assert!(matches!(one.transform, Transform::Static(_)));
}

#[test]
fn cameras() {
    let s = parse(
        "camera { type pinhole eye 0 0 5 target 0 0 0 up 0 1 0 fov 45 aspect 2 shift 0.1 0.2 }",
    );
    let c = s.camera.unwrap();
    assert!(close_m(
        c.transform.first(),
        Mat4::from_translation(Vec3::new(0.0, 0.0, 5.0))
    ));
    assert_eq!(
        c.lens,
        Lens::Pinhole {
            fov: 45.0,
            aspect: 2.0,
            shift: Vec2::new(0.1, 0.2)
        }
    );
    assert_eq!(c.shutter, (0.0, 0.0));
    let s = parse("camera { type thinlens shutter 0 1 transform { translate 0 0 3 } fov 30 aspect 1 fdist 3 lensr 0.5 sides 6 rotation 15 }");
    let c = s.camera.unwrap();
    assert_eq!(c.shutter, (0.0, 1.0));
    assert!(
        matches!(c.lens, Lens::Thinlens { lens_sides: 6, lens_rotation, focus_distance, .. } if lens_rotation == 15.0 && focus_distance == 3.0)
    );
    // 0.07.3 motion steps and the 0.07.2 form without `times`; the last camera wins.
    let s = parse("camera { type spherical steps 2 times 1 2 { eye 0 0 5 target 0 0 0 up 0 1 0 } transform { translate 1 0 0 } }");
    assert!(
        matches!(&s.camera.as_ref().unwrap().transform, Transform::Motion { times, steps } if *times == (1.0, 2.0) && steps.len() == 2)
    );
    assert_eq!(s.camera.unwrap().lens, Lens::Spherical);
    let s = parse("camera { type fisheye steps 2 { eye 0 0 5 target 0 0 0 up 0 1 0 } { eye 0 0 6 target 0 0 0 up 0 1 0 } }\ncamera { type pinhole eye 1 0 0 target 0 0 0 up 0 1 0 fov 10 aspect 1 }");
    assert!(matches!(s.camera.unwrap().lens, Lens::Pinhole { fov, .. } if fov == 10.0));
    let s = parse("camera { type fisheye steps 2 { eye 0 0 5 target 0 0 0 up 0 1 0 } { eye 0 0 6 target 0 0 0 up 0 1 0 } }");
    assert!(
        matches!(&s.camera.unwrap().transform, Transform::Motion { times, .. } if *times == (0.0, 1.0))
    );
    // Unknown lens: warning, one token skipped, no camera.
    let s = parse("camera { type thinlens2 eye 0 0 5 target 0 0 0 up 0 1 0 fov }");
    assert!(s.camera.is_none() && warned(&s, "thinlens2") && warned(&s, "no camera"));
}

#[test]
fn shaders_and_modifiers() {
    let s = parse(concat!(
        "shader { name u type uber diff 0.1 0.2 0.3 diff.blend 0.25 spec 1 1 1 glossy 2 samples 9 }\n",
        "shader { name c type constant 0.5 0.5 0.5 }\n",
        "shader { name c2 type constant color 2 2 2 }\n",
        "shader { name id type id }\n",
        "shader { name vg type view-global }\n",
        "shader { name ao type amb-occ2 }\n",
        "shader { name w type ward diff 1 1 1 spec 1 1 1 rough 0.1 0.2 }\n",
        "shader { name x type plasma }\n",
        "shader { name c type mirror refl 1 1 1 }\n",
        "modifier { name p type perlin function 1 size 2 scale 3 }\n",
        "modifier { name q type wobble }\n",
    ));
    let k = |n: &str| &s.shaders[s.shader_index(n).unwrap()].kind;
    assert_eq!(
        k("u"),
        &ShaderKind::Uber {
            diffuse: Color::new(0.1, 0.2, 0.3),
            diffuse_texture: None,
            diffuse_blend: 0.25,
            specular: Color::WHITE,
            specular_texture: None,
            specular_blend: 0.25,
            glossyness: 1.0,
            samples: 9
        }
    );
    assert_eq!(
        k("c"),
        &ShaderKind::Constant {
            color: Color::gray(0.5)
        },
        "the first declaration wins"
    );
    assert_eq!(
        k("c2"),
        &ShaderKind::Constant {
            color: Color::gray(2.0)
        }
    );
    assert_eq!(k("id"), &ShaderKind::ShowInstanceId);
    assert_eq!(k("vg"), &ShaderKind::ViewGlobal);
    assert_eq!(
        k("ao"),
        &ShaderKind::AmbientOcclusion {
            bright: Color::WHITE,
            texture: None,
            dark: Color::BLACK,
            samples: 32,
            max_dist: 0.0
        }
    );
    assert!(
        matches!(k("w"), ShaderKind::Ward { samples: 4, roughness_y, .. } if *roughness_y == 0.2)
    );
    assert!(
        s.shader_index("x").is_none()
            && warned(&s, "`plasma`")
            && warned(&s, "\"c\" is already in use")
    );
    assert_eq!(s.modifiers.len(), 1);
    assert_eq!(
        s.modifiers[0].kind,
        ModifierKind::Perlin {
            function: 1,
            size: 2.0,
            scale: 3.0
        }
    );
}

#[test]
fn generic_mesh_in_full() {
    let s = parse(concat!(
        "shader { name a type diffuse diff 1 0 0 }\nshader { name b type diffuse diff 0 1 0 }\n",
        "object { shaders 3 a None b modifiers 1 None type generic-mesh name m\n",
        " points 4 0 0 0 1 0 0 1 1 0 0 1 0\n triangles 2 0 1 2 0 2 3\n",
        " normals facevarying 0 0 1 0 0 1 0 0 1 0 0 1 0 0 1 0 0 1\n",
        " uvs vertex 0 0 1 0 1 1 0 1\n face_shaders 0 2\n}\n",
    ));
    let GeometryKind::Mesh(m) = &s.geometries[0].kind else {
        panic!()
    };
    assert_eq!(
        (
            m.points.len(),
            m.triangles.clone(),
            m.face_shaders.as_deref()
        ),
        (4, vec![[0, 1, 2], [0, 2, 3]], Some(&[0u8, 2][..]))
    );
    assert!(matches!(&m.normals, MeshAttr::FaceVarying(n) if n.len() == 6 && n[5] == Vec3::Z));
    assert!(matches!(&m.uvs, MeshAttr::Vertex(u) if u[2] == Vec2::ONE));
    let i = &s.instances[0];
    assert_eq!(
        (i.name.as_str(), i.shaders.clone(), i.modifiers.clone()),
        ("m.instance", vec![Some(0), None, Some(1)], vec![None])
    );
    assert!(warned(&s, "shader \"None\""));
    assert_eq!(s.triangle_count(), 2);
}

#[test]
fn other_object_types() {
    let s = parse(concat!(
        "shader { name s type diffuse diff 1 1 1 }\n",
        "object { shader s type mesh name lm 3 1\n v 0 0 0 0 0 1 0 0\n v 1 0 0 0 0 1 1 0\n v 0 1 0 0 0 1 0 1\n t 0 1 2 }\n",
        "object { shader s type flat-mesh name fm 3 1 v 0 0 0 0 0 1 0 0 v 1 0 0 0 0 1 1 0 v 0 1 0 0 0 1 0 1 t 0 2 1 }\n",
        "object { shader s type hair name h segments 2 width 0.1 points 20 0 0 0 0 0 1 0 0 2 1 0 0 1 0 1 1 0 2 9 9 }\n",
        "object { shader s type particles name p points 2 0 0 0 1 1 1 num 1 radius 0.5 }\n",
        "object { shader s type bezier-mesh name bz n 4 4 wrap false false points",
        " 0 0 0 1 0 0 2 0 0 3 0 0 0 1 0 1 1 1 2 1 1 3 1 0 0 2 0 1 2 1 2 2 1 3 2 0 0 3 0 1 3 0 2 3 0 3 3 0 subdivs 4 }\n",
        "object { shader s accel bih type torus name t r 0.3 2 }\n",
        "object { shader s type cylinder }\nobject { shader s type banchoff }\n",
        "object { shader s type sphereflake name sf }\n",
        "object { shader s type plane p 0 1 0 n 0 1 0 }\n",
        "object { shader s type gumbo name g subdivs 3 smooth false }\n",
        "object { shader s type julia name j }\n",
        "object { noinstance type sphere name ns }\n",
        "instance { name twice geometry ns transform steps 2 times 0 1 { } { translate 0 1 0 } shaders 1 s modifier none }\n",
        "instance { name ghost geometry nowhere transform { } shader s }\n",
        "object { shader s type klein name k 1 }\n",
    ));
    let g = |n: &str| &s.geometries[s.geometry_index(n).unwrap_or_else(|| panic!("{n}"))].kind;
    assert!(
        matches!(g("lm"), GeometryKind::Mesh(m) if matches!(m.normals, MeshAttr::Vertex(_)) && matches!(m.uvs, MeshAttr::Vertex(_)))
    );
    assert!(
        matches!(g("fm"), GeometryKind::Mesh(m) if m.normals.is_none() && m.triangles == vec![[0, 2, 1]])
    );
    assert!(warned(&s, "`flat-mesh` is deprecated"));
    assert!(
        matches!(g("h"), GeometryKind::Hair { segments: 2, points, .. } if points.len() == 6),
        "two strands of three points"
    );
    assert!(warned(&s, "trailing numbers"));
    assert!(
        matches!(g("p"), GeometryKind::Particles { source: ParticleSource::Inline(p), num: Some(1), radius } if p.len() == 2 && *radius == 0.5)
    );
    assert!(
        matches!(g("bz"), GeometryKind::BezierMesh { nu: 4, nv: 4, subdivs: 4, smooth: true, points, .. } if points.len() == 16)
    );
    assert_eq!(
        g("t"),
        &GeometryKind::Torus {
            radius_inner: 0.3,
            radius_outer: 2.0
        }
    );
    assert_eq!(
        s.geometries[s.geometry_index("t").unwrap()]
            .accel
            .as_deref(),
        Some("bih")
    );
    assert_eq!(
        g("sf"),
        &GeometryKind::Sphereflake {
            level: 2,
            axis: Vec3::Z,
            radius: 1.0
        }
    );
    assert!(
        matches!(g("@sc_1::cylinder_1"), GeometryKind::Cylinder)
            && matches!(g("@sc_1::banchoff_1"), GeometryKind::Banchoff)
    );
    assert_eq!(
        g("g"),
        &GeometryKind::Gumbo {
            subdivs: 3,
            smooth: false
        }
    );
    assert_eq!(
        g("j"),
        &GeometryKind::Julia {
            q: [-0.4, 0.2, 0.3, -0.2],
            iterations: 15,
            epsilon: 1e-5
        }
    );
    assert!(s.instance("ns.instance").is_none());
    let twice = s.instance("twice").unwrap();
    assert!(twice.transform.is_motion() && twice.modifiers == vec![None]);
    assert!(s.instance("ghost").is_none() && warned(&s, "geometry \"nowhere\" was not declared"));
    assert!(s.geometry_index("k").is_none() && warned(&s, "unrecognized object type `klein`"));
}

#[test]
fn lights() {
    let s = parse(concat!(
        "light { type point power 10 10 10 p 1 2 3 }\n",
        "light { type point color 1 0.5 0 power 4 p 0 0 0 }\n",
        "light { type directional source 0 5 0 target 0 0 0 radius 2 emit 1 1 1 }\n",
        "light { type directional source 0 5 0 target 0 0 0 radius 2 emit 1 1 1 intensity 3 }\n",
        "light { type sunsky up 0 0 1 east 0 1 0 sundir 1 0 1 turbidity 3 ground.color 0.1 0.2 0.3 }\n",
        "light { type sunsky up 0 0 1 east 0 1 0 sundir 1 0 1 turbidity 3 samples 4 ground.extendsky true }\n",
        "light { type cornellbox corner0 -1 -1 -1 corner1 1 1 1 left 1 0 0 right 0 0 1 top 1 1 1 bottom 1 1 1 back 1 1 1 emit 5 5 5 }\n",
        "light { type mesh name old emit 2 2 2 samples 3 3 1 v 0 0 0 0 0 1 0 0 v 1 0 0 0 0 1 0 0 v 0 1 0 0 0 1 0 0 t 0 1 2 }\n",
        "light { type laser }\n",
    ));
    let k: Vec<&LightKind> = s.lights.iter().map(|l| &l.kind).collect();
    assert_eq!(
        k[0],
        &LightKind::Point {
            center: Vec3::new(1.0, 2.0, 3.0),
            power: Color::gray(10.0)
        }
    );
    assert_eq!(
        k[1],
        &LightKind::Point {
            center: Vec3::ZERO,
            power: Color::new(4.0, 2.0, 0.0)
        }
    );
    assert!(
        matches!(k[2], LightKind::Directional { radiance, dir, .. } if *radiance == Color::WHITE && *dir == Vec3::new(0.0, -5.0, 0.0))
    );
    assert!(
        matches!(k[3], LightKind::Directional { radiance, .. } if *radiance == Color::gray(3.0))
    );
    assert!(
        matches!(k[4], LightKind::Sunsky { samples: 64, ground_extend_sky: false, ground_color, .. } if *ground_color == Color::new(0.1, 0.2, 0.3))
    );
    assert!(matches!(
        k[5],
        LightKind::Sunsky {
            samples: 4,
            ground_extend_sky: true,
            ..
        }
    ));
    assert!(
        matches!(k[6], LightKind::CornellBox { samples: 16, radiance, .. } if *radiance == Color::gray(5.0))
    );
    assert!(matches!(k[7], LightKind::Mesh { samples: 3, triangles, .. } if triangles.len() == 1));
    assert_eq!(s.lights[7].name, "old");
    assert_eq!(s.lights.len(), 8);
    assert!(warned(&s, "`laser`") && warned(&s, "`power <color>` is deprecated"));
}

#[test]
fn override_background_and_names() {
    let s = parse("override later true\nshader { name later type id }\nbackground { color 1 0 0 }\nbackground { color 0 1 0 }");
    assert_eq!(
        s.override_shader,
        Some(OverrideShader {
            shader: 0,
            photons: true
        })
    );
    assert_eq!(s.background, Some(Color::new(1.0, 0.0, 0.0)));
    assert!(warned(&s, "second background"));
    let s = parse("shader { name a type id }\noverride a false\noverride none false");
    assert!(s.override_shader.is_none());
    let s = parse("override ghost false");
    assert!(s.override_shader.is_none() && warned(&s, "\"ghost\" was not declared"));
    assert!(warned(&s, "no camera"));
    assert!(parse("accel kdtree").warnings[0]
        .message
        .contains("accelerator"));
}

fn write(dir: &Path, rel: &str, text: &[u8]) {
    let p = dir.join(rel);
    std::fs::create_dir_all(p.parent().unwrap()).unwrap();
    std::fs::write(p, text).unwrap();
}

#[test]
fn search_paths_and_files() {
    let d = tempfile::tempdir().unwrap();
    let r = d.path();
    write(r, "maps/wood.png", b"x");
    write(r, "meshes/bunny.obj", b"v 0 0 0\n");
    write(r, "meshes/dots.bin", &[0u8; 24]);
    write(
        r,
        "lib/more.sc",
        b"shader { name tex2 type phong texture wood.png spec 1 1 1 20 }\n",
    );
    write(
        r,
        "main.sc",
        concat!(
            "texturepath maps\nincludepath lib\ninclude more.sc\n",
            "shader { name s type shiny texture maps/wood.png refl 0.5 }\n",
            "object { shader s type file-mesh name b filename meshes\\bunny.obj smooth_normals true }\n",
            "object { shader s type particles name d filename meshes/dots.bin little_endian radius 0.1 }\n",
            "light { type ibl image wood.png center 0 0 1 up 0 1 0 lock false samples 8 lowsamples 2 }\n",
        )
        .as_bytes(),
    );
    let s = parse_file(&r.join("main.sc")).unwrap();
    let files: Vec<&str> = s.files.iter().map(|f| f.as_str()).collect();
    assert_eq!(
        files,
        [
            "lib/more.sc",
            "maps/wood.png",
            "meshes/bunny.obj",
            "meshes/dots.bin"
        ]
    );
    assert!(
        matches!(&s.shaders[0].kind, ShaderKind::Phong { texture: Some(t), .. } if t.as_str() == "maps/wood.png")
    );
    assert!(
        matches!(&s.geometries[0].kind, GeometryKind::FileMesh { path, smooth_normals: true } if path.as_str() == "meshes/bunny.obj")
    );
    assert!(matches!(
        &s.geometries[1].kind,
        GeometryKind::Particles {
            source: ParticleSource::File {
                little_endian: true,
                ..
            },
            num: None,
            ..
        }
    ));
    assert!(matches!(
        &s.lights[0].kind,
        LightKind::Ibl {
            samples: 8,
            low_samples: 2,
            lock: false,
            ..
        }
    ));
    assert!(s.resolve(&s.files[2]).is_file());
    // The summary printed by `sunfarm check`.
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sunfarm"))
        .arg("check")
        .arg(r.join("main.sc"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let text = String::from_utf8(out.stdout).unwrap();
    assert!(
        text.contains("resolution:  640 x 480")
            && text.contains("camera:      none")
            && text.contains("files:       4"),
        "{text}"
    );
}

#[test]
fn check_command_reports_errors_and_json() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "bad.sc", b"image {\n  resolution 1 x\n}\n");
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sunfarm"))
        .arg("check")
        .arg(d.path().join("bad.sc"))
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(1));
    let err = String::from_utf8(out.stderr).unwrap();
    assert!(err.starts_with("bad.sc:2:16: expected an integer"), "{err}");
    write(
        d.path(),
        "ok.sc",
        b"image { resolution 4 3 }\ncamera { type fisheye eye 0 0 1 target 0 0 0 up 0 1 0 }\n",
    );
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sunfarm"))
        .args(["check", "--json"])
        .arg(d.path().join("ok.sc"))
        .output()
        .unwrap();
    assert!(out.status.success());
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).unwrap();
    assert_eq!(v["image"]["width"], 4);
    assert_eq!(v["camera"]["lens"], "Fisheye");
}

#[test]
fn sca_format() {
    let d = tempfile::tempdir().unwrap();
    write(d.path(), "t.png", b"x");
    let sca = concat!(
        "% translated\nparameter resolutionX integer 320\nparam resolutionY int 240\np aa.min int 0\np aa.max int 1\np filter string gaussian\n",
        "p gi.engine string path\np gi.path.samples int 8\no ::options\n",
        "p transform matrix row 1 0 0 0 0 1 0 5 0 0 1 10 0 0 0 1\np fov float 45\np aspect float 1.5\nc cam1 pinhole\n",
        "p camera string cam1\np bucket.order string \"reverse row\"\noptions ::options\n",
        "p diffuse color \"sRGB linear\" 0.5 0.6 0.7\ns red diffuse\n",
        "p line color \"sRGB nonlinear\" 1 0 0\ns wire wireframe\n",
        "p texture string t.png\np scale float 2\nm bumpy bump_map\n",
        "p points point[] vertex 4 0 0 0 1 0 0 1 1 0 0 1 0\np quads int[] 4 0 1 2 3\n",
        "p normals vector[] facevarying 4 0 0 1 0 0 1 0 0 1 0 0 1\np faceshaders int[] 1 1\ng quad quad_mesh\n",
        "p points point[] vertex 2 -1 -1 -1 2 1 0.5\ng b box\n",
        "p shaders string[] 2 red wire\np modifiers str[] 1 bumpy\np transform matrix col 1 0 0 0 0 1 0 0 0 0 1 0 2 0 0 1\ni quad.instance quad\n",
        "p shaders str[] 1 wire\np bogus float 3\ni b.instance b\n",
        "p color color \"sRGB linear\" 0.1 0.2 0.3\nshd background.shader constant\ng background background\n",
        "p shaders string[] 1 background.shader\ni background.instance background\n",
        "p center point 0 10 0\np power color \"sRGB linear\" 100 100 100\nl pl point\n",
        "p radiance color \"sRGB linear\" 1 1 1\np points point[] vertex 3 0 0 0 1 0 0 0 1 0\np triangles int[] 3 0 1 2\nlight ml triangle_mesh\n",
    );
    write(d.path(), "t.sca", sca.as_bytes());
    let s = parse_file(&d.path().join("t.sca")).unwrap();
    assert_eq!(
        (
            s.image.width,
            s.image.height,
            s.image.aa_max,
            s.image.filter
        ),
        (320, 240, 1, Filter::Gaussian)
    );
    assert_eq!(s.gi, GiSettings::Path { samples: 8 });
    assert_eq!((s.bucket.order, s.bucket.reverse), (BucketOrder::Row, true));
    let cam = s.camera.as_ref().unwrap();
    assert_eq!(
        cam.transform.first().w_axis,
        glam::Vec4::new(0.0, 5.0, 10.0, 1.0)
    );
    assert!(matches!(cam.lens, Lens::Pinhole { fov, aspect, .. } if fov == 45.0 && aspect == 1.5));
    assert!(
        matches!(s.shaders[1].kind, ShaderKind::Wireframe { line, fill, .. } if line == Color::new(1.0, 0.0, 0.0) && fill == Color::WHITE)
    );
    assert!(
        matches!(&s.modifiers[0].kind, ModifierKind::Bump { scale, texture } if *scale == 2.0 && texture.as_str() == "t.png")
    );
    let GeometryKind::Mesh(q) = &s.geometries[0].kind else {
        panic!()
    };
    assert_eq!(
        q.triangles,
        vec![[0, 1, 2], [0, 2, 3]],
        "a quad is split along its a–c diagonal"
    );
    assert!(matches!(&q.normals, MeshAttr::FaceVarying(n) if n.len() == 6));
    assert_eq!(q.face_shaders, Some(vec![1, 1]));
    assert_eq!(
        s.geometries[1].kind,
        GeometryKind::Box {
            min: Vec3::splat(-1.0),
            max: Vec3::new(2.0, 1.0, 0.5)
        },
        "a box spans the bounds of its points"
    );
    assert_eq!(s.instances.len(), 2);
    assert_eq!(s.instances[0].shaders, vec![Some(0), Some(1)]);
    assert_eq!(s.instances[0].transform.first().w_axis.x, 2.0);
    assert_eq!(s.background, Some(Color::new(0.1, 0.2, 0.3)));
    assert!(
        matches!(s.lights[0].kind, LightKind::Point { power, .. } if power == Color::gray(100.0))
    );
    assert!(matches!(&s.lights[1].kind, LightKind::Mesh { triangles, .. } if triangles.len() == 1));
    assert!(warned(&s, "unused parameter \"bogus\""));
    // .sc includes .sca and the other way round.
    write(
        d.path(),
        "main.sc",
        b"include t.sca\nshader { name late type id }\n",
    );
    let s = parse_file(&d.path().join("main.sc")).unwrap();
    assert_eq!(s.shaders.len(), 4);
    write(d.path(), "bad.sca", b"p x float 1\nfrobnicate now\n");
    let e = parse_file(&d.path().join("bad.sca")).unwrap_err();
    assert_eq!(
        (e.line, e.message.as_str()),
        (2, "unknown .sca statement `frobnicate`")
    );
    write(
        d.path(),
        "java.sca",
        b"plugin shader mine <code>\n</code>\n",
    );
    assert!(parse_file(&d.path().join("java.sca"))
        .unwrap_err()
        .message
        .contains("Java code"));
}
