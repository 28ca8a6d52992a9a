//! The integration tests, built as one test binary: one compile of the
//! shared helpers and one link instead of one per file (the files were
//! separate binaries, and linking each against the whole service cost more
//! than running them). Run one file's tests with its module name as the
//! filter, e.g. `cargo test --release --test suite farm_jobs::`.
//! `tests/job_control.rs` and `tests/farm_isolation.rs` stay binaries of
//! their own: the ETA test measures throughput, and the isolation tests
//! measure the CPU of this process's render children, so neither may share
//! the process or the machine with other files' tests.

mod common;
mod conformance;
mod golden_suite;

mod api_hardening;
mod api_http;
mod cli_submit;
mod cli_tools;
mod dashboard_e2e;
mod dashboard_http;
mod exr_output;
mod farm_blobs;
mod farm_crash;
mod farm_deploy;
mod farm_faults;
mod farm_jobs;
mod farm_sequences;
mod farm_webhooks;
mod farm_workers;
mod http_fuzz;
mod postgres_tls;
mod readme_examples;
mod render_bvh;
mod render_cancel;
mod render_contract;
mod render_gi;
mod render_gi_golden;
mod render_golden;
mod render_parts_textures;
mod render_samplers;
mod scale_out;
mod scene_budget;
mod scene_errors;
mod scene_examples;
mod scene_fuzz;
mod scene_grammar;
mod tool_conformance;
mod users_quotas;
mod users_reload;
mod users_roles;
mod users_worker_role;
