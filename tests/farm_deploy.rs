//! deploy/ cannot be built here (no container engine), so these read the
//! files: the Kubernetes manifests are parsed and cross-checked, the
//! Dockerfile and compose file are checked for what the service relies on.
use yaml_rust2::{Yaml, YamlLoader};

fn read(rel: &str) -> String {
    std::fs::read_to_string(format!("{}/{rel}", env!("CARGO_MANIFEST_DIR"))).unwrap()
}

fn by_kind<'a>(docs: &'a [Yaml], kind: &str) -> &'a Yaml {
    let found: Vec<&Yaml> = docs
        .iter()
        .filter(|d| d["kind"].as_str() == Some(kind))
        .collect();
    assert_eq!(found.len(), 1, "expected one {kind}");
    found[0]
}

#[test]
fn kubernetes_manifests_are_consistent() {
    let docs = YamlLoader::load_from_str(&read("deploy/k8s/sunfarm.yaml")).unwrap();
    for d in &docs {
        assert!(
            d["apiVersion"].as_str().is_some(),
            "document without apiVersion"
        );
        assert!(
            d["metadata"]["name"].as_str().is_some(),
            "document without a name"
        );
    }
    let pvc = by_kind(&docs, "PersistentVolumeClaim");
    let deploy = by_kind(&docs, "Deployment");
    let service = by_kind(&docs, "Service");
    assert_eq!(deploy["apiVersion"].as_str(), Some("apps/v1"));

    // SQLite has one writer: one replica, never two pods on the volume.
    let spec = &deploy["spec"];
    assert_eq!(spec["replicas"].as_i64(), Some(1));
    assert_eq!(spec["strategy"]["type"].as_str(), Some("Recreate"));
    assert_eq!(
        pvc["spec"]["accessModes"][0].as_str(),
        Some("ReadWriteOnce")
    );
    assert!(pvc["spec"]["resources"]["requests"]["storage"]
        .as_str()
        .is_some());

    // Selector ↔ pod labels ↔ service selector.
    let labels = &spec["template"]["metadata"]["labels"];
    for (k, v) in spec["selector"]["matchLabels"].as_hash().unwrap() {
        assert_eq!(&labels[k.as_str().unwrap()], v);
    }
    for (k, v) in service["spec"]["selector"].as_hash().unwrap() {
        assert_eq!(&labels[k.as_str().unwrap()], v);
    }

    let pod = &spec["template"]["spec"];
    assert_eq!(pod["securityContext"]["runAsNonRoot"].as_bool(), Some(true));
    assert_ne!(pod["securityContext"]["runAsUser"].as_i64(), Some(0));
    let container = &pod["containers"][0];
    let env = |name: &str| -> Option<String> {
        container["env"]
            .as_vec()
            .unwrap()
            .iter()
            .find(|e| e["name"].as_str() == Some(name))
            .and_then(|e| e["value"].as_str().map(String::from))
    };
    // Shutdown grace fits in the pod's termination grace period.
    let grace: i64 = env("SUNFARM_SHUTDOWN_GRACE").unwrap().parse().unwrap();
    assert!(pod["terminationGracePeriodSeconds"].as_i64().unwrap() > grace);

    // The data volume is the PVC, mounted where SUNFARM_DATA points.
    let data_dir = env("SUNFARM_DATA").unwrap();
    let mount = container["volumeMounts"]
        .as_vec()
        .unwrap()
        .iter()
        .find(|m| m["mountPath"].as_str() == Some(data_dir.as_str()))
        .expect("SUNFARM_DATA is not a mounted volume");
    let volume = pod["volumes"]
        .as_vec()
        .unwrap()
        .iter()
        .find(|v| v["name"] == mount["name"])
        .unwrap();
    assert_eq!(
        volume["persistentVolumeClaim"]["claimName"],
        pvc["metadata"]["name"]
    );

    // Probes on /healthz (liveness) and /readyz (readiness), on the served port.
    let port = &container["ports"][0];
    let listen_port: i64 = env("SUNFARM_LISTEN")
        .unwrap()
        .rsplit(':')
        .next()
        .unwrap()
        .parse()
        .unwrap();
    assert_eq!(port["containerPort"].as_i64(), Some(listen_port));
    for (probe, path) in [
        ("livenessProbe", "/healthz"),
        ("readinessProbe", "/readyz"),
        ("startupProbe", "/healthz"),
    ] {
        let get = &container[probe]["httpGet"];
        assert_eq!(get["path"].as_str(), Some(path), "{probe}");
        assert_eq!(get["port"], port["name"], "{probe}");
    }
    // The service targets that port.
    assert_eq!(service["spec"]["ports"][0]["targetPort"], port["name"]);

    // Every SUNFARM_* variable set is one `sunfarm serve` knows.
    let known = [
        "SUNFARM_LISTEN",
        "SUNFARM_DATA",
        "SUNFARM_THREADS",
        "SUNFARM_TOKEN",
        "SUNFARM_MAX_UPLOAD_MB",
        "SUNFARM_MAX_PIXELS",
        "SUNFARM_MAX_SAMPLES",
        "SUNFARM_SHUTDOWN_GRACE",
        "SUNFARM_LOG_FORMAT",
    ];
    for e in container["env"].as_vec().unwrap() {
        let name = e["name"].as_str().unwrap();
        assert!(known.contains(&name), "unknown variable {name}");
    }
}

#[test]
fn dockerfile_is_multi_stage_non_root_with_a_data_volume() {
    let text = read("deploy/Dockerfile");
    let froms = text.lines().filter(|l| l.starts_with("FROM ")).count();
    assert!(froms >= 2, "not multi-stage");
    let user = text
        .lines()
        .filter_map(|l| l.strip_prefix("USER "))
        .last()
        .expect("no USER");
    assert!(
        !user.starts_with("root") && !user.starts_with('0'),
        "runs as root"
    );
    assert!(text.contains("VOLUME [\"/data\"]"));
    assert!(text.contains("SUNFARM_DATA=/data"));
    // Every path the build copies exists.
    for line in text
        .lines()
        .filter(|l| l.starts_with("COPY ") && !l.contains("--from"))
    {
        let parts: Vec<&str> = line.split_whitespace().collect();
        for src in &parts[1..parts.len() - 1] {
            let path = format!("{}/{src}", env!("CARGO_MANIFEST_DIR"));
            assert!(
                std::path::Path::new(&path).exists(),
                "COPY source {src} missing"
            );
        }
    }
}

#[test]
fn compose_runs_the_image_with_a_data_volume() {
    let docs = YamlLoader::load_from_str(&read("deploy/compose.yaml")).unwrap();
    let svc = &docs[0]["services"]["sunfarm"];
    assert_eq!(
        svc["build"]["dockerfile"].as_str(),
        Some("deploy/Dockerfile")
    );
    assert_eq!(svc["environment"]["SUNFARM_DATA"].as_str(), Some("/data"));
    let volume = svc["volumes"][0].as_str().unwrap();
    let (name, path) = volume.split_once(':').unwrap();
    assert_eq!(path, "/data");
    assert!(
        !docs[0]["volumes"][name].is_badvalue(),
        "volume {name} not declared"
    );
}
