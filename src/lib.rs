//! sunfarm: a render farm for Sunflow `.sc` scenes.
//!
//! Data flows one way: bytes → [`scene`] (tokenizer, parser, typed description)
//! → [`render`] (build, trace, sample, film) → buckets → [`image_io`].
//! [`farm`] drives [`render`] through one narrow call ("render bucket k of a
//! built scene"); [`api`] and [`store`] sit on top. The render core never
//! imports HTTP or database code.

pub mod api;
pub mod cli;
pub mod farm;
pub mod image_io;
pub mod render;
pub mod scene;
pub mod sequence;
pub mod store;
pub mod users;
