//! The TAAC trainer (std, faer). Not yet built: see the open issues for the learning
//! engine, the methods and the CLI. It will write policy files only through
//! [`taac_infer::format::encode`], so the trainer and the target share one format.
