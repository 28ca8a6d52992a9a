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

/// Flags `sunfarm serve` and `sunfarm worker` read from the environment.
const SERVE_ENV: &[&str] = &[
    "SUNFARM_LISTEN",
    "SUNFARM_DATA",
    "SUNFARM_DATABASE_URL",
    "SUNFARM_THREADS",
    "SUNFARM_LEASE_SECONDS",
    "SUNFARM_TOKEN",
    "SUNFARM_MAX_UPLOAD_MB",
    "SUNFARM_MAX_PIXELS",
    "SUNFARM_MAX_SAMPLES",
    "SUNFARM_SHUTDOWN_GRACE",
    "SUNFARM_LOG_FORMAT",
];
const WORKER_ENV: &[&str] = &[
    "SUNFARM_DATABASE_URL",
    "SUNFARM_THREADS",
    "SUNFARM_WORKER_NAME",
    "SUNFARM_LEASE_SECONDS",
    "SUNFARM_DATA",
    "SUNFARM_SHUTDOWN_GRACE",
    "SUNFARM_LOG_FORMAT",
];

fn named<'a>(docs: &'a [Yaml], kind: &str, name: &str) -> &'a Yaml {
    docs.iter()
        .find(|d| d["kind"].as_str() == Some(kind) && d["metadata"]["name"].as_str() == Some(name))
        .unwrap_or_else(|| panic!("no {kind} {name}"))
}

fn env_entry<'a>(container: &'a Yaml, name: &str) -> &'a Yaml {
    container["env"]
        .as_vec()
        .unwrap()
        .iter()
        .find(|e| e["name"].as_str() == Some(name))
        .unwrap_or_else(|| panic!("{name} not set"))
}

fn labels_match(selector: &Yaml, labels: &Yaml) {
    let selector = selector.as_hash().expect("selector");
    assert!(!selector.is_empty());
    for (k, v) in selector {
        assert_eq!(&labels[k.as_str().unwrap()], v, "selector {k:?}");
    }
}

#[test]
fn scale_out_kubernetes_manifests_are_consistent() {
    let docs = YamlLoader::load_from_str(&read("deploy/k8s/scale.yaml")).unwrap();
    for d in &docs {
        assert!(d["apiVersion"].as_str().is_some());
        assert!(d["metadata"]["name"].as_str().is_some());
    }

    // PostgreSQL: a StatefulSet with its headless service and a volume per pod.
    let pg = named(&docs, "StatefulSet", "sunfarm-postgres");
    let pg_service = named(&docs, "Service", "sunfarm-postgres");
    assert_eq!(pg["spec"]["serviceName"], pg_service["metadata"]["name"]);
    assert_eq!(pg_service["spec"]["clusterIP"].as_str(), Some("None"));
    labels_match(
        &pg["spec"]["selector"]["matchLabels"],
        &pg["spec"]["template"]["metadata"]["labels"],
    );
    labels_match(
        &pg_service["spec"]["selector"],
        &pg["spec"]["template"]["metadata"]["labels"],
    );
    let pg_container = &pg["spec"]["template"]["spec"]["containers"][0];
    let claim = &pg["spec"]["volumeClaimTemplates"][0];
    assert!(pg_container["volumeMounts"]
        .as_vec()
        .unwrap()
        .iter()
        .any(|m| m["name"] == claim["metadata"]["name"]));
    assert_eq!(
        env_entry(pg_container, "POSTGRES_PASSWORD")["valueFrom"]["secretKeyRef"]["name"].as_str(),
        Some("sunfarm-db")
    );

    // API servers: two stateless replicas that render nothing, behind a service.
    let server = named(&docs, "Deployment", "sunfarm-server");
    let service = named(&docs, "Service", "sunfarm");
    assert_eq!(server["spec"]["replicas"].as_i64(), Some(2));
    let server_labels = &server["spec"]["template"]["metadata"]["labels"];
    labels_match(&server["spec"]["selector"]["matchLabels"], server_labels);
    labels_match(&service["spec"]["selector"], server_labels);
    let sc = &server["spec"]["template"]["spec"]["containers"][0];
    assert_eq!(sc["args"][0].as_str(), Some("serve"));
    assert_eq!(
        env_entry(sc, "SUNFARM_THREADS")["value"].as_str(),
        Some("0")
    );
    let port = &sc["ports"][0];
    assert_eq!(service["spec"]["ports"][0]["targetPort"], port["name"]);
    for (probe, path) in [("livenessProbe", "/healthz"), ("readinessProbe", "/readyz")] {
        assert_eq!(sc[probe]["httpGet"]["path"].as_str(), Some(path));
        assert_eq!(sc[probe]["httpGet"]["port"], port["name"]);
    }

    // Workers: render only; the database URL from the same secret everywhere.
    let worker = named(&docs, "Deployment", "sunfarm-worker");
    let worker_labels = &worker["spec"]["template"]["metadata"]["labels"];
    labels_match(&worker["spec"]["selector"]["matchLabels"], worker_labels);
    assert_ne!(
        worker_labels, server_labels,
        "the service must not select workers"
    );
    let wc = &worker["spec"]["template"]["spec"]["containers"][0];
    assert_eq!(wc["args"][0].as_str(), Some("worker"));
    for (container, known) in [(sc, SERVE_ENV), (wc, WORKER_ENV)] {
        let url = env_entry(container, "SUNFARM_DATABASE_URL");
        assert_eq!(
            url["valueFrom"]["secretKeyRef"]["name"].as_str(),
            Some("sunfarm-db")
        );
        for e in container["env"].as_vec().unwrap() {
            let name = e["name"].as_str().unwrap();
            assert!(
                known.contains(&name),
                "{name} is not a flag of this command"
            );
        }
        // Each pod has its own cache folder.
        let data = env_entry(container, "SUNFARM_DATA")["value"]
            .as_str()
            .unwrap();
        let mount = container["volumeMounts"]
            .as_vec()
            .unwrap()
            .iter()
            .find(|m| m["mountPath"].as_str() == Some(data))
            .expect("SUNFARM_DATA is not mounted");
        let pod = if std::ptr::eq(container, sc) {
            server
        } else {
            worker
        };
        let volume = pod["spec"]["template"]["spec"]["volumes"]
            .as_vec()
            .unwrap()
            .iter()
            .find(|v| v["name"] == mount["name"])
            .unwrap();
        assert!(
            !volume["emptyDir"].is_badvalue(),
            "cache is not an emptyDir"
        );
        let grace: i64 = env_entry(container, "SUNFARM_SHUTDOWN_GRACE")["value"]
            .as_str()
            .unwrap()
            .parse()
            .unwrap();
        assert!(
            pod["spec"]["template"]["spec"]["terminationGracePeriodSeconds"]
                .as_i64()
                .unwrap()
                > grace
        );
    }
    // Worker names come from the pod name (unique, stable across restarts).
    assert_eq!(
        env_entry(wc, "SUNFARM_WORKER_NAME")["valueFrom"]["fieldRef"]["fieldPath"].as_str(),
        Some("metadata.name")
    );

    // The autoscaler scales the worker deployment on the queue depth metric.
    let hpa = by_kind(&docs, "HorizontalPodAutoscaler");
    assert_eq!(hpa["apiVersion"].as_str(), Some("autoscaling/v2"));
    let target = &hpa["spec"]["scaleTargetRef"];
    assert_eq!(target["kind"].as_str(), Some("Deployment"));
    assert_eq!(target["name"], worker["metadata"]["name"]);
    let metric = &hpa["spec"]["metrics"][0];
    assert_eq!(metric["type"].as_str(), Some("External"));
    assert_eq!(
        metric["external"]["metric"]["name"].as_str(),
        Some("sunfarm_queue_depth")
    );
    assert!(hpa["spec"]["minReplicas"].as_i64().unwrap() >= 1);
    assert!(hpa["spec"]["maxReplicas"].as_i64() > hpa["spec"]["minReplicas"].as_i64());
}

#[test]
fn scale_out_compose_runs_postgres_a_server_and_three_workers() {
    let docs = YamlLoader::load_from_str(&read("deploy/compose.scale.yaml")).unwrap();
    let services = &docs[0]["services"];
    let (pg, server, worker) = (
        &services["postgres"],
        &services["server"],
        &services["worker"],
    );
    assert!(pg["image"].as_str().unwrap().starts_with("postgres:"));
    assert_eq!(server["command"][0].as_str(), Some("serve"));
    assert_eq!(worker["command"][0].as_str(), Some("worker"));
    assert_eq!(worker["deploy"]["replicas"].as_i64(), Some(3));
    assert_eq!(server["environment"]["SUNFARM_THREADS"].as_str(), Some("0"));
    for (svc, known) in [(server, SERVE_ENV), (worker, WORKER_ENV)] {
        let url = svc["environment"]["SUNFARM_DATABASE_URL"].as_str().unwrap();
        assert!(
            url.starts_with("postgres://") && url.contains("@postgres:5432/"),
            "{url}"
        );
        assert_eq!(
            svc["depends_on"]["postgres"]["condition"].as_str(),
            Some("service_healthy")
        );
        assert_eq!(
            svc["build"]["dockerfile"].as_str(),
            Some("deploy/Dockerfile")
        );
        for (k, _) in svc["environment"].as_hash().unwrap() {
            let name = k.as_str().unwrap();
            assert!(
                known.contains(&name),
                "{name} is not a flag of this command"
            );
        }
    }
    let volume = pg["volumes"][0]
        .as_str()
        .unwrap()
        .split(':')
        .next()
        .unwrap();
    assert!(!docs[0]["volumes"][volume].is_badvalue());
    // The single-node file stays as it was: SQLite, no database URL.
    let single = YamlLoader::load_from_str(&read("deploy/compose.yaml")).unwrap();
    let env = &single[0]["services"]["sunfarm"]["environment"];
    assert!(env["SUNFARM_DATABASE_URL"].is_badvalue());
    assert!(
        env["SUNFARM_THREADS"].is_badvalue(),
        "0 would mean API only"
    );
}
