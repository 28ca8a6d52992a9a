//! deploy/ cannot be built here (no container engine), so these read the
//! files: the Kubernetes manifests are parsed and cross-checked, the
//! Dockerfile and compose file are checked for what the service relies on.
//! Environment variables and subcommands are checked against the built
//! binary's own `--help`.
use yaml_rust2::{Yaml, YamlLoader};

/// The environment variables a subcommand reads, from its `--help`
/// (`[env: NAME=]`).
fn env_of(subcommand: &str) -> Vec<String> {
    let out = std::process::Command::new(env!("CARGO_BIN_EXE_sunfarm"))
        .args([subcommand, "--help"])
        .output()
        .unwrap();
    assert!(out.status.success(), "sunfarm {subcommand} --help");
    let help = String::from_utf8(out.stdout).unwrap();
    let names: Vec<String> = help
        .split("[env: ")
        .skip(1)
        .map(|rest| rest.split(['=', ']']).next().unwrap().to_string())
        .collect();
    assert!(names.len() > 3, "no variables in {help}");
    names
}

/// The port of an `ADDRESS:PORT` value.
fn port_of(addr: &str) -> i64 {
    addr.rsplit(':').next().unwrap().parse().unwrap()
}

/// An image reference that names a version (a tag other than `latest`, or
/// a digest), and says it is a placeholder.
fn assert_pinned_placeholder(manifest: &str, image: &str) {
    let pinned = image.contains('@')
        || image
            .rsplit_once(':')
            .is_some_and(|(repo, tag)| !repo.is_empty() && !tag.contains('/') && tag != "latest");
    assert!(pinned, "image {image} is not pinned to a version");
    let line = manifest
        .lines()
        .position(|l| l.contains(&format!("image: {image}")))
        .unwrap();
    let before: Vec<&str> = manifest.lines().take(line).collect();
    assert!(
        before
            .iter()
            .rev()
            .take(4)
            .any(|l| l.contains("Placeholder")),
        "image {image} is not documented as a placeholder"
    );
}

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
    let known = env_of("serve");
    for e in container["env"].as_vec().unwrap() {
        let name = e["name"].as_str().unwrap();
        assert!(known.iter().any(|k| k == name), "unknown variable {name}");
    }
    // It listens on the pod's address, so the token is required.
    let token = &container["env"]
        .as_vec()
        .unwrap()
        .iter()
        .find(|e| e["name"].as_str() == Some("SUNFARM_TOKEN"))
        .expect("no SUNFARM_TOKEN")["valueFrom"]["secretKeyRef"];
    assert_eq!(token["name"].as_str(), Some("sunfarm"));
    assert!(
        token["optional"].is_badvalue(),
        "the token must not be optional"
    );
    let text = read("deploy/k8s/sunfarm.yaml");
    assert_pinned_placeholder(&text, container["image"].as_str().unwrap());
}

#[test]
fn dockerfile_is_multi_stage_non_root_with_a_data_volume() {
    let text = read("deploy/Dockerfile");
    let froms = text.lines().filter(|l| l.starts_with("FROM ")).count();
    assert!(froms >= 2, "not multi-stage");
    let user = text
        .lines()
        .filter_map(|l| l.strip_prefix("USER "))
        .next_back()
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
    let (serve_env, worker_env) = (env_of("serve"), env_of("worker"));
    for (container, known) in [(sc, &serve_env), (wc, &worker_env)] {
        let url = env_entry(container, "SUNFARM_DATABASE_URL");
        assert_eq!(
            url["valueFrom"]["secretKeyRef"]["name"].as_str(),
            Some("sunfarm-db")
        );
        for e in container["env"].as_vec().unwrap() {
            let name = e["name"].as_str().unwrap();
            assert!(
                known.iter().any(|k| k == name),
                "{name} is not a flag of this command"
            );
        }
        assert_pinned_placeholder(
            &read("deploy/k8s/scale.yaml"),
            container["image"].as_str().unwrap(),
        );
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
    // The servers listen on their pod addresses: the token is required.
    let token = &env_entry(sc, "SUNFARM_TOKEN")["valueFrom"]["secretKeyRef"];
    assert_eq!(token["name"].as_str(), Some("sunfarm"));
    assert!(
        token["optional"].is_badvalue(),
        "the token must not be optional"
    );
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
    let (serve_env, worker_env) = (env_of("serve"), env_of("worker"));
    for (svc, known) in [(server, &serve_env), (worker, &worker_env)] {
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
                known.iter().any(|k| k == name),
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

/// The runtime stage of the Dockerfile (after its last FROM).
fn runtime_stage(dockerfile: &str) -> &str {
    let at = dockerfile.rfind("\nFROM ").expect("no runtime stage");
    &dockerfile[at..]
}

/// The JSON array of an exec-form instruction (`CMD [...]`), joined lines.
fn exec_form(text: &str, instruction: &str) -> Vec<String> {
    let joined = text.replace("\\\n", " ");
    let line = joined
        .lines()
        .find(|l| l.trim_start().starts_with(instruction))
        .unwrap_or_else(|| panic!("no {instruction}"));
    let array = &line[line.find('[').expect("not exec form")..];
    serde_json::from_str(array).unwrap()
}

#[test]
fn dockerfile_has_ca_certificates_a_healthcheck_and_a_dependency_layer() {
    let text = read("deploy/Dockerfile");
    let runtime = runtime_stage(&text);
    assert!(runtime.contains("ca-certificates"), "no CA certificates");
    assert!(
        !runtime
            .lines()
            .any(|l| !l.trim_start().starts_with('#') && l.contains("curl")),
        "the runtime image needs no curl"
    );
    // HEALTHCHECK runs the image's own binary (the ENTRYPOINT).
    let entrypoint = exec_form(runtime, "ENTRYPOINT");
    let check = exec_form(runtime, "HEALTHCHECK");
    assert_eq!(check[..2], [entrypoint[0].clone(), "healthcheck".into()]);
    assert!(runtime.contains(&format!(
        "COPY --from=build {} {}",
        entrypoint[0], entrypoint[0]
    )));
    // With no URL it probes /healthz on the port the image listens on.
    let help = std::process::Command::new(env!("CARGO_BIN_EXE_sunfarm"))
        .args(["healthcheck", "--help"])
        .output()
        .unwrap();
    let help = String::from_utf8(help.stdout).unwrap();
    let listen = runtime
        .split_whitespace()
        .find_map(|w| w.strip_prefix("SUNFARM_LISTEN="))
        .unwrap();
    let default_url = format!("http://127.0.0.1:{}/healthz", port_of(listen));
    if check.len() == 2 {
        assert!(
            help.contains(&format!("[default: {default_url}]")),
            "{help}"
        );
    } else {
        assert_eq!(check[2], default_url);
    }

    // Dependencies are fetched and built in a layer of their own, before
    // the sources are copied, with a stand-in for every bench and test
    // target Cargo.toml declares (or cargo refuses the manifest).
    let build = &text[..text.rfind("\nFROM ").unwrap()];
    let manifest = build
        .find("COPY Cargo.toml Cargo.lock")
        .expect("manifest copied alone");
    let sources = build.find("COPY src ").expect("sources copied");
    let deps = build[manifest..sources].replace("\\\n", " ");
    assert!(
        deps.contains("cargo fetch") && deps.contains("cargo build"),
        "{deps}"
    );
    let cargo_toml = read("Cargo.toml");
    for kind in ["bench", "test"] {
        let names: Vec<&str> = cargo_toml
            .split(&format!("[[{kind}]]"))
            .skip(1)
            .filter_map(|b| b.split("name = \"").nth(1))
            .map(|n| n.split('"').next().unwrap())
            .collect();
        assert!(!names.is_empty(), "no [[{kind}]] targets");
        for name in names {
            assert!(deps.contains(name), "no stand-in for {kind} {name}");
        }
    }
    // The final build sees the real sources, not the stand-ins' build.
    assert!(build[sources..].contains("touch src/lib.rs src/main.rs"));
}

/// (default host address, container port) of a `${VAR:-HOST:PORT}:PORT` mapping.
fn published(mapping: &str) -> (String, i64) {
    let default = mapping
        .split(":-")
        .nth(1)
        .and_then(|r| r.split('}').next())
        .unwrap_or(mapping);
    let container: i64 = mapping.rsplit(':').next().unwrap().parse().unwrap();
    (default.to_string(), container)
}

/// The URL a compose health check probes with `sunfarm healthcheck`.
fn compose_check_url(svc: &Yaml) -> String {
    let test: Vec<&str> = svc["healthcheck"]["test"]
        .as_vec()
        .expect("no healthcheck")
        .iter()
        .map(|v| v.as_str().unwrap())
        .collect();
    assert_eq!(test[..3], ["CMD", "/usr/local/bin/sunfarm", "healthcheck"]);
    test[3].to_string()
}

#[test]
fn compose_publishes_on_loopback_and_checks_the_health_of_every_process() {
    let single = YamlLoader::load_from_str(&read("deploy/compose.yaml")).unwrap();
    let scale = YamlLoader::load_from_str(&read("deploy/compose.scale.yaml")).unwrap();
    let servers = [
        &single[0]["services"]["sunfarm"],
        &scale[0]["services"]["server"],
    ];
    for svc in servers {
        let env = &svc["environment"];
        let listen = env["SUNFARM_LISTEN"].as_str().unwrap();
        let (host, port) = published(svc["ports"][0].as_str().unwrap());
        assert!(host.starts_with("127.0.0.1:"), "published on {host}");
        assert_eq!(port, port_of(listen));
        // Open inside the container only because the host side is loopback.
        assert_eq!(env["SUNFARM_ALLOW_OPEN"].as_str(), Some("true"));
        assert_eq!(
            compose_check_url(svc),
            format!("http://127.0.0.1:{}/readyz", port_of(listen))
        );
    }
    let worker = &scale[0]["services"]["worker"];
    let probes = worker["environment"]["SUNFARM_HEALTH_LISTEN"]
        .as_str()
        .unwrap();
    assert!(probes.starts_with("127.0.0.1:"), "{probes}");
    assert_eq!(compose_check_url(worker), format!("http://{probes}/readyz"));
    assert_eq!(
        worker["depends_on"]["server"]["condition"].as_str(),
        Some("service_healthy")
    );
}

#[test]
fn kubernetes_workers_have_probes_and_prometheus_scrapes_with_the_token() {
    let scale = YamlLoader::load_from_str(&read("deploy/k8s/scale.yaml")).unwrap();
    let worker = named(&scale, "Deployment", "sunfarm-worker");
    let wc = &worker["spec"]["template"]["spec"]["containers"][0];
    let probes = env_entry(wc, "SUNFARM_HEALTH_LISTEN")["value"]
        .as_str()
        .unwrap();
    // The kubelet probes the pod's address.
    assert!(probes.starts_with("0.0.0.0:"), "{probes}");
    let port = wc["ports"]
        .as_vec()
        .unwrap()
        .iter()
        .find(|p| p["containerPort"].as_i64() == Some(port_of(probes)))
        .expect("no container port for the probes");
    for (probe, path) in [
        ("startupProbe", "/healthz"),
        ("livenessProbe", "/healthz"),
        ("readinessProbe", "/readyz"),
    ] {
        assert_eq!(wc[probe]["httpGet"]["path"].as_str(), Some(path), "{probe}");
        assert_eq!(wc[probe]["httpGet"]["port"], port["name"], "{probe}");
    }

    // The ServiceMonitor scrapes both manifests' API services with the
    // token the servers require.
    let single = YamlLoader::load_from_str(&read("deploy/k8s/sunfarm.yaml")).unwrap();
    let monitoring = YamlLoader::load_from_str(&read("deploy/k8s/monitoring.yaml")).unwrap();
    let monitor = by_kind(&monitoring, "ServiceMonitor");
    assert_eq!(
        monitor["apiVersion"].as_str(),
        Some("monitoring.coreos.com/v1")
    );
    let selected = &monitor["spec"]["selector"]["matchExpressions"][0];
    let endpoint = &monitor["spec"]["endpoints"][0];
    assert_eq!(endpoint["path"].as_str(), Some("/metrics"));
    let credentials = &endpoint["authorization"]["credentials"];
    for (docs, deployment) in [(&single, "sunfarm"), (&scale, "sunfarm-server")] {
        let service = named(docs, "Service", "sunfarm");
        let label = &service["metadata"]["labels"][selected["key"].as_str().unwrap()];
        assert!(
            selected["values"].as_vec().unwrap().contains(label),
            "the ServiceMonitor does not select {label:?}"
        );
        assert_eq!(endpoint["port"], service["spec"]["ports"][0]["name"]);
        let server = named(docs, "Deployment", deployment);
        let sc = &server["spec"]["template"]["spec"]["containers"][0];
        let token = &env_entry(sc, "SUNFARM_TOKEN")["valueFrom"]["secretKeyRef"];
        assert_eq!(credentials["name"], token["name"]);
        assert_eq!(credentials["key"], token["key"]);
    }
}

/// The server pods read the users file from a Secret mounted as a folder
/// (a subPath mount would never see the Secret's updates, so reloads would
/// not happen), and the compose override mounts it where SUNFARM_USERS
/// points; every variable is one `sunfarm serve` knows.
#[test]
fn servers_read_the_users_file_from_a_secret() {
    let known = env_of("serve");
    assert!(known.iter().any(|v| v == "SUNFARM_USERS"));
    for (file, deployment) in [
        ("deploy/k8s/sunfarm.yaml", "sunfarm"),
        ("deploy/k8s/scale.yaml", "sunfarm-server"),
    ] {
        let docs = YamlLoader::load_from_str(&read(file)).unwrap();
        let Some(deploy) = docs.iter().find(|d| {
            d["kind"].as_str() == Some("Deployment")
                && d["metadata"]["name"]
                    .as_str()
                    .is_some_and(|n| n == deployment)
        }) else {
            panic!("{file}: no Deployment {deployment}");
        };
        let pod = &deploy["spec"]["template"]["spec"];
        let container = &pod["containers"][0];
        let path = env_entry(container, "SUNFARM_USERS")["value"]
            .as_str()
            .unwrap()
            .to_string();
        let mount = container["volumeMounts"]
            .as_vec()
            .unwrap()
            .iter()
            .find(|m| path.starts_with(&format!("{}/", m["mountPath"].as_str().unwrap())))
            .unwrap_or_else(|| panic!("{file}: {path} is not in a mounted volume"));
        assert!(
            mount["subPath"].is_badvalue(),
            "{file}: subPath mounts do not update"
        );
        assert_eq!(mount["readOnly"].as_bool(), Some(true), "{file}");
        let volume = pod["volumes"]
            .as_vec()
            .unwrap()
            .iter()
            .find(|v| v["name"] == mount["name"])
            .unwrap();
        assert_eq!(
            volume["secret"]["secretName"].as_str(),
            Some("sunfarm-users"),
            "{file}"
        );
        let key = path.rsplit('/').next().unwrap();
        assert!(
            read(file).contains(&format!("--from-file={key}")),
            "{file} does not say how to create the secret with key {key}"
        );
    }
    let docs = YamlLoader::load_from_str(&read("deploy/compose.users.yaml")).unwrap();
    let svc = &docs[0]["services"]["sunfarm"];
    for (name, _) in svc["environment"].as_hash().unwrap() {
        let name = name.as_str().unwrap();
        assert!(
            known.iter().any(|v| v == name),
            "{name} is not a serve variable"
        );
    }
    let target = svc["secrets"][0]["target"].as_str().unwrap();
    assert_eq!(
        svc["environment"]["SUNFARM_USERS"].as_str(),
        Some(format!("/run/secrets/{target}").as_str())
    );
    let source = svc["secrets"][0]["source"].as_str().unwrap();
    assert!(docs[0]["secrets"][source]["file"].as_str().is_some());
}
