//! Plants by name, as every command-line tool accepts them. Names and descriptions come
//! from each plant's own [`Spec`](crate::Spec), so they are written once.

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

/// The plant called `name`, ready for `reset`.
///
/// # Errors
/// [`UnknownPlant`], listing the known names.
pub fn make(name: &str) -> Result<Box<dyn Env>, UnknownPlant> {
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
                .join(", "),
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
        let err = make("CartPole-v1").err().unwrap();
        assert!(
            err.to_string()
                .starts_with("unknown plant 'CartPole-v1' (known: MountainCarContinuous-v0, ")
        );
    }
}
