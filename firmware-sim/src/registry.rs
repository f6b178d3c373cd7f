//! Plants by name, as every command-line tool accepts them. Names and descriptions come
//! from each plant's own [`Spec`](crate::Spec), so they are written once.

use crate::bridge::{BridgeError, GymEnv};
use crate::env::{Env, Episode, Plant};
use crate::plants::{
    Cartpole, InvertedDoublePendulum, InvertedPendulum, MountainCar, Pendulum, Task,
};

fn boxed<P: Plant + 'static>(plant: P) -> Box<dyn Env> {
    Box::new(Episode::new(plant))
}

/// Constructors of every built-in plant, in the order `plants` lists them.
pub static PLANTS: &[fn() -> Box<dyn Env>] = &[
    || boxed(MountainCar::new()),
    || boxed(Pendulum::new()),
    || boxed(Cartpole::new(Task::Swingup)),
    || boxed(Cartpole::new(Task::Balance)),
    || boxed(InvertedPendulum::new()),
    || boxed(InvertedDoublePendulum::new()),
];

/// `(name, description)` of every built-in plant.
pub fn list() -> Vec<(&'static str, &'static str)> {
    PLANTS
        .iter()
        .map(|build| {
            let spec = build().spec().clone();
            (spec.name, spec.description)
        })
        .collect()
}

/// A name that is not in the registry.
#[derive(Clone, Debug, PartialEq, Eq, thiserror::Error)]
#[error("unknown plant '{name}' (known: {known})")]
pub struct UnknownPlant {
    /// The name asked for.
    pub name: String,
    /// The registry's names, comma-separated.
    pub known: String,
}

/// Why [`make`] gave no environment.
#[derive(Clone, Debug, PartialEq, thiserror::Error)]
pub enum MakeError {
    /// Not a built-in plant, nor a `gym:` name.
    #[error(transparent)]
    Unknown(#[from] UnknownPlant),
    /// A `gym:` name whose bridge did not start.
    #[error(transparent)]
    Bridge(#[from] BridgeError),
}

/// The plant called `name`, ready for `reset`: a built-in plant, or `gym:ID` for
/// Gymnasium's `ID` through the [bridge](crate::bridge) (a Python child process).
///
/// # Errors
/// [`MakeError::Unknown`], listing the known names; [`MakeError::Bridge`] when the
/// bridge cannot start the environment.
pub fn make(name: &str) -> Result<Box<dyn Env>, MakeError> {
    if let Some(id) = name.strip_prefix(crate::bridge::PREFIX) {
        return Ok(Box::new(GymEnv::new(id)?));
    }
    Ok(builtin(name)?)
}

/// `count` independent environments `name`, for parallel rollouts: built-in plants are
/// made `count` times; a `gym:` name starts one child process hosting all of them.
///
/// # Errors
/// As [`make`].
pub fn make_many(name: &str, count: usize) -> Result<Vec<Box<dyn Env>>, MakeError> {
    if let Some(id) = name.strip_prefix(crate::bridge::PREFIX) {
        let envs = GymEnv::many(id, count)?;
        return Ok(envs
            .into_iter()
            .map(|e| Box::new(e) as Box<dyn Env>)
            .collect());
    }
    (0..count).map(|_| Ok(builtin(name)?)).collect()
}

fn builtin(name: &str) -> Result<Box<dyn Env>, UnknownPlant> {
    PLANTS
        .iter()
        .map(|build| build())
        .find(|env| env.spec().name == name)
        .ok_or_else(|| UnknownPlant {
            name: name.to_string(),
            known: list()
                .iter()
                .map(|(n, _)| *n)
                .collect::<Vec<_>>()
                .join(", ")
                + ", or gym:ID for a Gymnasium environment",
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_plant_is_found_by_its_name_and_described() {
        for (name, description) in list() {
            assert_eq!(make(name).unwrap().spec().name, name);
            assert!(!description.is_empty());
        }
        assert_eq!(make_many("Pendulum-v1", 3).unwrap().len(), 3);
        assert!(make_many("CartPole-v1", 2).is_err());
        let err = make("CartPole-v1").err().unwrap();
        assert!(
            err.to_string()
                .starts_with("unknown plant 'CartPole-v1' (known: MountainCarContinuous-v0, ")
        );
    }
}
