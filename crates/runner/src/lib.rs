//! polydem's runner: job files and their sweeps ([`job`]), checkpoint files ([`checkpoint`]),
//! prepared samples on files ([`prepared`]), which build made a result ([`provenance`]), the SQLite store ([`store`]), the worker that runs
//! one run ([`worker`], [`remote`]), the scheduler with its launchers ([`scheduler`]) and the
//! accuracy driver ([`accuracy`]); workers of every session share the machine's cores through
//! [`cores`].

pub mod accuracy;
pub mod checkpoint;
pub mod cores;
pub mod job;
pub mod prepared;
pub mod provenance;
pub mod remote;
pub mod scheduler;
pub mod store;
pub mod time_use;
pub mod worker;
