//! sunfarm: a render farm for Sunflow `.sc` scenes.
//!
//! Data flows one way: bytes → [`scene`] (tokenizer, parser, typed description)
//! → [`render`] (build, trace, sample, film) → buckets → [`image_io`].
//! [`farm`] (jobs, scheduler, render processes) drives [`render`] through one
//! narrow call ("render bucket k of a built scene"). [`store`] (sqlx,
//! migrations) is the bottom layer of the service, under [`farm`]; [`api`]
//! (axum routes) and [`cli`] sit on top. [`sequence`] is the frame-pattern
//! grammar both the CLI and the farm use. The render core never imports HTTP
//! or database code.

pub mod api;
pub mod cli;
pub mod farm;
pub mod image_io;
pub mod render;
pub mod scene;
pub mod sequence;
pub mod store;
pub mod users;
