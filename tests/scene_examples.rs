//! Every `.sc` of the Sunflow examples copied into `tests/scenes/sunflow/`
//! parses, and facts of each description match what the file says.
use glam::{Mat4, Vec3};
use std::path::{Path, PathBuf};
use sunfarm::scene::*;

const EX: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/tests/scenes/sunflow");

fn load(rel: &str) -> Scene {
    let p = Path::new(EX).join(rel);
    parse_file(&p).unwrap_or_else(|e| panic!("{rel}: {e}"))
}

fn close(a: f32, b: f32) -> bool {
    (a - b).abs() <= 1e-4 * (1.0 + a.abs().max(b.abs()))
}

fn close_c(c: Color, r: f32, g: f32, b: f32) -> bool {
    close(c.r, r) && close(c.g, g) && close(c.b, b)
}

fn close_m(a: Mat4, b: Mat4) -> bool {
    a.to_cols_array()
        .iter()
        .zip(b.to_cols_array())
        .all(|(x, y)| (x - y).abs() < 1e-4 * (1.0 + y.abs()))
}

fn srgb(v: f32) -> f32 {
    if v <= 0.04045 {
        v / 12.92
    } else {
        ((v + 0.055) / 1.055).powf(2.4)
    }
}

fn shader<'a>(s: &'a Scene, name: &str) -> &'a ShaderKind {
    &s.shaders[s
        .shader_index(name)
        .unwrap_or_else(|| panic!("no shader {name}"))]
    .kind
}

fn geometry<'a>(s: &'a Scene, name: &str) -> &'a GeometryKind {
    &s.geometries[s
        .geometry_index(name)
        .unwrap_or_else(|| panic!("no geometry {name}"))]
    .kind
}

fn mesh<'a>(s: &'a Scene, name: &str) -> &'a TriangleMesh {
    match geometry(s, name) {
        GeometryKind::Mesh(m) => m,
        other => panic!("{name} is {other:?}"),
    }
}

fn find_sc(dir: &Path, out: &mut Vec<PathBuf>) {
    for e in std::fs::read_dir(dir).unwrap() {
        let p = e.unwrap().path();
        if p.is_dir() {
            find_sc(&p, out);
        } else if p.extension().is_some_and(|e| e == "sc") {
            out.push(p);
        }
    }
}

#[test]
fn every_example_scene_parses() {
    let mut files = Vec::new();
    find_sc(Path::new(EX), &mut files);
    assert!(files.len() >= 45, "found only {} scenes", files.len());
    for f in &files {
        let s = parse_file(f).unwrap_or_else(|e| panic!("{}: {e}", f.display()));
        // Every instance refers to a real geometry, shader and modifier.
        for i in &s.instances {
            assert!(i.geometry < s.geometries.len());
            assert!(i.shaders.iter().flatten().all(|&k| k < s.shaders.len()));
            assert!(i.modifiers.iter().flatten().all(|&k| k < s.modifiers.len()));
        }
        for g in &s.geometries {
            if let GeometryKind::Mesh(m) = &g.kind {
                assert!(
                    m.triangles
                        .iter()
                        .flatten()
                        .all(|&v| (v as usize) < m.points.len()),
                    "{}",
                    g.name
                );
            }
        }
        // The JSON form of `sunfarm check --json` serialises.
        serde_json::to_string(&s).unwrap();
    }
}

#[test]
fn bump_demo() {
    let s = load("bump_demo.sc");
    assert_eq!(
        (
            s.image.width,
            s.image.height,
            s.image.aa_min,
            s.image.aa_max
        ),
        (800, 450, 0, 1)
    );
    assert_eq!(s.image.filter, Filter::Triangle);
    let cam = s.camera.as_ref().unwrap();
    assert!(
        matches!(cam.lens, Lens::Pinhole { fov, aspect, .. } if fov == 30.0 && close(aspect, 1.777_777_8))
    );
    assert_eq!(
        cam.transform.first().w_axis.truncate(),
        Vec3::new(-18.19, 8.97, -0.93)
    );
    assert_eq!(s.lights.len(), 1);
    match &s.lights[0].kind {
        LightKind::Sunsky {
            sun_dir,
            turbidity,
            samples,
            up,
            ..
        } => {
            assert_eq!(
                (*sun_dir, *turbidity, *samples, *up),
                (Vec3::new(-1.0, 1.0, -1.0), 2.0, 32, Vec3::Y)
            );
        }
        k => panic!("{k:?}"),
    }
    assert_eq!(s.modifiers.len(), 5);
    assert!(
        matches!(&s.modifiers[0].kind, ModifierKind::NormalMap { texture } if texture.as_str() == "textures/brick_normal.jpg")
    );
    assert!(matches!(&s.modifiers[1].kind, ModifierKind::Bump { scale, .. } if *scale == 0.02));
    match shader(&s, "glassy") {
        ShaderKind::Glass {
            eta,
            absorption_distance,
            absorption_color,
            ..
        } => {
            assert_eq!((*eta, *absorption_distance), (1.2, 7.0));
            assert!(close_c(*absorption_color, srgb(0.2), srgb(0.7), srgb(0.2)));
        }
        k => panic!("{k:?}"),
    }
    assert!(
        matches!(shader(&s, "floor"), ShaderKind::Diffuse { texture: Some(t), .. } if t.as_str() == "textures/brick_color.jpg")
    );
    assert!(matches!(
        geometry(&s, "teapot_0"),
        GeometryKind::Teapot {
            subdivs: 20,
            smooth: true
        }
    ));
    assert!(
        matches!(&s.geometries[0].kind, GeometryKind::Plane(PlaneDesc::Points { p1, .. }) if *p1 == Vec3::new(4.0, 0.0, 3.0))
    );
    // `instance` blocks re-use teapot_0 with their own shader and modifier.
    let t1 = s.instance("teapot_1").unwrap();
    assert_eq!(t1.geometry, s.geometry_index("teapot_0").unwrap());
    assert_eq!(t1.shaders, vec![s.shader_index("simple_yellow")]);
    assert_eq!(s.modifiers[t1.modifiers[0].unwrap()].name, "bumpy_04");
    let expected = Mat4::from_translation(Vec3::new(-1.5, 0.0, -3.0))
        * Mat4::from_rotation_y(245f32.to_radians())
        * Mat4::from_scale(Vec3::splat(0.018))
        * Mat4::from_rotation_x(-90f32.to_radians());
    assert!(close_m(t1.transform.first(), expected));
    assert_eq!(s.instances.len(), 6);
    assert_eq!(s.files.len(), 6);
    assert!(s.files.iter().all(|f| s.resolve(f).is_file()));
}

#[test]
fn cornell_box_jensen() {
    let s = load("cornell_box_jensen.sc");
    assert_eq!(
        s.trace_depths,
        TraceDepths {
            diffuse: 4,
            reflection: 3,
            refraction: 2
        }
    );
    assert_eq!(
        (
            s.photons.caustics,
            s.photons.emit,
            s.photons.gather,
            s.photons.radius
        ),
        (CausticMap::Kd, 1_000_000, 100, 0.5)
    );
    // The irr-cache block is inside /* */; igi (with the `b` alias) wins.
    assert_eq!(
        s.gi,
        GiSettings::Igi {
            samples: 64,
            sets: 1,
            c: 0.00003,
            bias_samples: 0
        }
    );
    assert!(matches!(
        shader(&s, "debug_caustics"),
        ShaderKind::ViewCaustics
    ));
    assert!(matches!(shader(&s, "debug_gi"), ShaderKind::ViewIrradiance));
    assert!(
        matches!(shader(&s, "Mirror"), ShaderKind::Mirror { color } if close_c(*color, 0.7, 0.7, 0.7))
    );
    assert!(
        s.override_shader.is_none(),
        "override lines are commented out"
    );
    match &s.lights[0].kind {
        LightKind::CornellBox {
            corner0,
            corner1,
            radiance,
            samples,
            left,
            ..
        } => {
            assert_eq!(
                (*corner0, *corner1, *samples),
                (
                    Vec3::new(-60.0, -60.0, 0.0),
                    Vec3::new(60.0, 60.0, 100.0),
                    32
                )
            );
            assert!(close_c(*radiance, 15.0, 15.0, 15.0) && close_c(*left, 0.8, 0.25, 0.25));
        }
        k => panic!("{k:?}"),
    }
    // Legacy spheres: translate(c) · scale(r).
    let m = s.instances[0].transform.first();
    assert!(close_m(
        m,
        Mat4::from_translation(Vec3::new(-30.0, 30.0, 20.0)) * Mat4::from_scale(Vec3::splat(20.0))
    ));
    assert_eq!(s.instances[1].shaders, vec![s.shader_index("Glass")]);
    assert!(s.warnings.is_empty(), "{:?}", s.warnings);
}

#[test]
fn legacy_cornell_box_object_form() {
    let s = load("legacy-0.07.2/cornell_box_jensen.sc");
    assert_eq!(s.lights.len(), 1);
    assert!(matches!(
        s.lights[0].kind,
        LightKind::CornellBox { samples: 32, .. }
    ));
    assert_eq!(s.instances.len(), 2, "the box is a light, not an instance");
    assert!(s.warnings.iter().any(|w| w.message.contains("0.07.2")));
}

#[test]
fn gumbo_and_teapot() {
    let s = load("gumbo_and_teapot.sc");
    assert_eq!(
        s.geometries
            .iter()
            .filter(|g| matches!(g.kind, GeometryKind::Gumbo { .. }))
            .count(),
        5
    );
    assert_eq!(
        s.geometries
            .iter()
            .filter(|g| matches!(g.kind, GeometryKind::Teapot { .. }))
            .count(),
        5
    );
    assert!(s
        .geometries
        .iter()
        .any(|g| matches!(g.kind, GeometryKind::Teapot { smooth: false, .. })));
    assert!(s
        .geometries
        .iter()
        .any(|g| matches!(g.kind, GeometryKind::Plane(PlaneDesc::Normal { .. }))));
    assert!(matches!(shader(&s, "default"), ShaderKind::Shiny { shiny, .. } if *shiny == 0.1));
    assert!(
        matches!(shader(&s, "simple_red"), ShaderKind::Diffuse { diffuse, .. } if close_c(*diffuse, srgb(0.8), srgb(0.2), srgb(0.2)))
    );
    assert!(
        matches!(s.lights[0].kind, LightKind::Sunsky { turbidity, samples: 64, .. } if turbidity == 4.0)
    );
    assert_eq!(s.instances.len(), 11);
}

#[test]
fn julia() {
    let s = load("julia.sc");
    assert_eq!((s.image.width, s.image.height), (512, 512));
    assert_eq!(
        s.trace_depths,
        TraceDepths {
            diffuse: 1,
            reflection: 0,
            refraction: 0
        }
    );
    assert_eq!(s.gi, GiSettings::Path { samples: 16 });
    assert!(
        s.background.is_none(),
        "the background line is commented out"
    );
    match &s.lights[0].kind {
        LightKind::Spherical {
            radiance,
            center,
            radius,
            samples,
        } => {
            assert!(close_c(*radiance, 60.0, 60.0, 60.0 * srgb(0.6)));
            assert_eq!(
                (*center, *radius, *samples),
                (Vec3::new(-5.0, 7.0, 5.0), 2.0, 8)
            );
        }
        k => panic!("{k:?}"),
    }
    assert_eq!(
        geometry(&s, "left"),
        &GeometryKind::Julia {
            q: [-0.125, -0.256, 0.847, 0.0895],
            iterations: 8,
            epsilon: 0.001
        }
    );
    let m = s.instance("left.instance").unwrap().transform.first();
    let want = Mat4::from_rotation_x(-55f32.to_radians())
        * Mat4::from_rotation_y(45f32.to_radians())
        * Mat4::from_scale(Vec3::splat(2.0));
    assert!(close_m(m, want));
}

#[test]
fn sphereflake() {
    let s = load("sphereflake.sc");
    assert_eq!(
        (
            s.image.width,
            s.image.height,
            s.image.aa_min,
            s.image.aa_max,
            s.image.samples
        ),
        (1920, 1080, 2, 2, 4)
    );
    match &s.camera.as_ref().unwrap().lens {
        Lens::Thinlens {
            fov,
            focus_distance,
            lens_radius,
            lens_sides,
            ..
        } => {
            assert_eq!(
                (*fov, *focus_distance, *lens_radius, *lens_sides),
                (60.0, 5.0, 0.01, 0)
            );
        }
        l => panic!("{l:?}"),
    }
    assert_eq!(
        geometry(&s, "left"),
        &GeometryKind::Sphereflake {
            level: 7,
            axis: Vec3::Z,
            radius: 1.0
        }
    );
    assert!(
        matches!(shader(&s, "metal"), ShaderKind::Phong { power, samples: 4, .. } if *power == 30.0)
    );
    assert!(
        matches!(shader(&s, "ao"), ShaderKind::AmbientOcclusion { bright, samples: 32, max_dist, .. } if *bright == Color::WHITE && *max_dist == 0.0)
    );
    assert!(
        matches!(shader(&s, "glass"), ShaderKind::Glass { eta, absorption_distance, .. } if *eta == 1.333 && *absorption_distance == 15.0)
    );
}

/// The shader example files: (file, a shader, a check of it, number of shaders).
#[test]
fn shader_examples() {
    type Check = fn(&ShaderKind) -> bool;
    let table: &[(&str, &str, Check, usize)] = &[
        (
            "AO001.sc",
            "shader01",
            |k| matches!(k, ShaderKind::AmbientOcclusion { samples: 1, max_dist, .. } if *max_dist == 6.0),
            10,
        ),
        (
            "AO002.sc",
            "top_sphere",
            |k| matches!(k, ShaderKind::AmbientOcclusion { .. }),
            5,
        ),
        (
            "Glass001.sc",
            "shader01",
            |k| matches!(k, ShaderKind::Glass { eta, .. } if *eta == 1.1),
            10,
        ),
        (
            "Glass002.sc",
            "shader01",
            |k| matches!(k, ShaderKind::Glass { .. }),
            10,
        ),
        (
            "Glass003.sc",
            "shader01",
            |k| matches!(k, ShaderKind::Glass { absorption_distance, .. } if *absorption_distance > 0.0),
            10,
        ),
        (
            "Mirror001.sc",
            "shader01",
            |k| matches!(k, ShaderKind::Mirror { .. }),
            10,
        ),
        (
            "Phong001.sc",
            "shader01",
            |k| matches!(k, ShaderKind::Phong { power, samples: 4, .. } if *power == 1.0),
            10,
        ),
        (
            "Phong002.sc",
            "shader01",
            |k| matches!(k, ShaderKind::Phong { .. }),
            10,
        ),
        (
            "Phong003.sc",
            "ground",
            |k| matches!(k, ShaderKind::Phong { .. }),
            5,
        ),
        // `{ "sRGB nonlinear" 1.9 ... }` clamps to 1.
        (
            "Phong004.sc",
            "ground",
            |k| matches!(k, ShaderKind::Phong { specular, samples: 8, .. } if *specular == Color::WHITE),
            5,
        ),
        (
            "Shiny001.sc",
            "shader01",
            |k| matches!(k, ShaderKind::Shiny { shiny, .. } if *shiny == 0.1),
            10,
        ),
        (
            "Ward001.sc",
            "shader01",
            |k| matches!(k, ShaderKind::Ward { .. }),
            10,
        ),
        (
            "Ward002.sc",
            "shader01",
            |k| matches!(k, ShaderKind::Ward { roughness_x, roughness_y, .. } if roughness_x != roughness_y),
            10,
        ),
    ];
    for dir in ["shader_examples", "legacy-0.07.2/shader_examples"] {
        for (file, name, check, shaders) in table {
            let s = load(&format!("{dir}/{file}"));
            assert_eq!(s.shaders.len(), *shaders, "{dir}/{file}");
            let k = shader(&s, name);
            assert!(check(k), "{dir}/{file}: {k:?}");
            let array = s.geometries.len() == 10;
            if array {
                // example_array: two meshlights, a ground mesh, nine legacy spheres.
                assert_eq!(s.instances.len(), 10, "{file}");
                assert!(
                    matches!(s.lights[0].kind, LightKind::Mesh { radiance, samples: 32, ref triangles, .. } if close_c(radiance, 16.0, 16.0, 16.0) && triangles.len() == 2)
                );
                assert_eq!(mesh(&s, "Plane").points.len(), 8);
                assert_eq!(
                    s.files,
                    vec![AssetPath("include/example_array.geo.sc".into())]
                );
                assert_eq!(s.image.filter, Filter::Mitchell);
            } else {
                // example_scene: a point light, a meshlight, six generic meshes with vertex normals.
                assert_eq!(s.instances.len(), 6, "{file}");
                assert!(
                    matches!(s.lights[0].kind, LightKind::Point { power, .. } if close_c(power, 100.0, 100.0, 100.0))
                );
                assert_eq!(mesh(&s, "Sphere").triangles.len(), 760);
                assert!(
                    matches!(mesh(&s, "Sphere").normals, MeshAttr::Vertex(ref n) if n.len() == mesh(&s, "Sphere").points.len())
                );
                assert_eq!(s.triangle_count(), 2660);
            }
            if dir.starts_with("legacy") {
                // Deprecated top-level `bucket 32 row`, `filter mitchell`, `accel bih`.
                assert_eq!(s.bucket.order, BucketOrder::Row);
                assert!(s.warnings.iter().any(|w| w.message.contains("accelerator")));
            } else {
                assert!(s.warnings.is_empty(), "{file}: {:?}", s.warnings);
            }
        }
    }
}

#[test]
fn threeflow_exporter_scenes() {
    let dir = "third_party/threeflow.js/examples/renders";
    let s = load(&format!("{dir}/geometry_cubes.sc"));
    assert_eq!(
        s.instances.len(),
        1601,
        "1600 instances of one cube plus the floor"
    );
    let cube = s.instances[1].geometry;
    assert!(s.instances[1..].iter().all(|i| i.geometry == cube));

    let s = load(&format!("{dir}/geometry_buffer.sc"));
    assert_eq!(
        (
            s.image.aa_min,
            s.image.aa_max,
            s.image.samples,
            s.image.jitter
        ),
        (1, 2, 2, true)
    );
    assert_eq!(s.lights.len(), 3);
    assert!(
        matches!(&s.lights[0].kind, LightKind::Mesh { radiance, samples: 16, .. } if close_c(*radiance, 20.0, 20.0 * srgb(0.6), 20.0 * srgb(0.6)))
    );

    let s = load(&format!("{dir}/lights_point.sc"));
    assert_eq!(s.gi, GiSettings::Path { samples: 32 });
    assert!(
        matches!(s.lights[2].kind, LightKind::Point { center, power } if center == Vec3::new(0.0, 15.0, 0.0) && close_c(power, 3500.0, 3500.0, 3500.0))
    );

    let s = load(&format!("{dir}/materials_glass.sc"));
    assert!(s
        .shaders
        .iter()
        .any(|x| matches!(x.kind, ShaderKind::Glass { eta, .. } if eta == 0.8)));
    assert_eq!(s.instances.len(), 17);

    let s = load(&format!("{dir}/ignore_test.sc"));
    assert_eq!((s.image.aa_min, s.image.filter), (-1, Filter::Box));
    assert_eq!(s.geometries.len(), 18);
    assert_eq!(
        s.instances.len(),
        17,
        "one noinstance mesh is never instanced"
    );

    let s = load(&format!("{dir}/models_flamingo.sc"));
    let moved = s
        .instances
        .iter()
        .find(|i| i.transform.first().w_axis.x == -840.0)
        .expect("the `transform col` instance");
    assert_eq!(moved.transform.first().w_axis.y, 100.0);
    assert!(
        matches!(s.lights[0].kind, LightKind::Sunsky { sun_dir, .. } if sun_dir == Vec3::new(0.6, 0.8, 0.5))
    );

    for f in [
        "materials_constant",
        "materials_diffuse",
        "materials_mirror",
        "materials_phong",
        "materials_shiny",
        "materials_all",
        "lights_area",
    ] {
        let s = load(&format!("{dir}/{f}.sc"));
        assert!(
            s.camera.is_some() && !s.lights.is_empty() && !s.instances.is_empty(),
            "{f}"
        );
        assert!(s.warnings.is_empty(), "{f}: {:?}", s.warnings);
    }
    let s = load("third_party/threeflow.js/sunflow/test.sc");
    assert_eq!(s.instances.len(), 25);
    assert!(matches!(s.camera.as_ref().unwrap().lens, Lens::Pinhole { fov, .. } if fov == 75.0));
}
