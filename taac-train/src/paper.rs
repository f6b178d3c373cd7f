//! The paper's numbers that could be recovered (docs/algorithm.md section 14), for reports to set
//! their results beside: the final n-scores over its 14 tasks, read off its curves, and
//! TAAC's repeat frequency per task, read off its poster (both +-0.01 to 0.02).

/// Final n-score over the paper's 14 tasks, by method (its NeurIPS figure; SAC-Ntd, which
/// only that version has, and TAAC-Ntd, which only the appendix has, are absent).
pub const N_SCORES: [(&str, f64); 7] = [
    ("taac", 0.96),
    ("taac-1td", 0.92),
    ("sac-nrep", 0.78),
    ("sac-krep", 0.77),
    ("sac-ez", 0.71),
    ("sac-hybrid", 0.69),
    ("sac", 0.67),
];

/// TAAC's repeat frequency per task, by the task's name without its version (longest
/// names first, so that a prefix never shadows a longer name).
const REPEAT: [(&str, f64); 14] = [
    ("BipedalWalkerHardcore", 0.39),
    ("MountainCarContinuous", 0.89),
    ("LunarLanderContinuous", 0.74),
    ("InvertedDoublePendulum", 0.26),
    ("FetchPickAndPlace", 0.49),
    ("BipedalWalker", 0.25),
    ("HalfCheetah", 0.01),
    ("FetchSlide", 0.54),
    ("FetchReach", 0.09),
    ("FetchPush", 0.55),
    ("Walker2d", 0.26),
    ("Town01", 0.55),
    ("Hopper", 0.37),
    ("Ant", 0.13),
];

/// The paper's TAAC repeat frequency on `plant` (a built-in name or `gym:ID`), if the
/// paper has the task.
pub fn repeat_ratio(plant: &str) -> Option<f64> {
    let name = plant.strip_prefix("gym:").unwrap_or(plant);
    let base = name.split("-v").next().unwrap_or(name);
    REPEAT.iter().find(|(t, _)| *t == base).map(|(_, r)| *r)
}

/// The paper's final n-score of `method`, if it has one.
pub fn n_score(method: &str) -> Option<f64> {
    N_SCORES.iter().find(|(m, _)| *m == method).map(|(_, s)| *s)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tasks_by_name_and_methods_in_the_papers_order() {
        assert_eq!(repeat_ratio("MountainCarContinuous-v0"), Some(0.89));
        assert_eq!(repeat_ratio("gym:LunarLanderContinuous-v3"), Some(0.74));
        assert_eq!(repeat_ratio("InvertedDoublePendulum-v5"), Some(0.26));
        assert_eq!(repeat_ratio("gym:BipedalWalker-v3"), Some(0.25));
        assert_eq!(repeat_ratio("gym:BipedalWalkerHardcore-v3"), Some(0.39));
        assert_eq!(
            (
                repeat_ratio("Pendulum-v1"),
                repeat_ratio("cartpole-swingup")
            ),
            (None, None)
        );
        assert!(N_SCORES.windows(2).all(|w| w[0].1 >= w[1].1));
        assert_eq!(
            (n_score("sac-krep"), n_score("taac-ntd")),
            (Some(0.77), None)
        );
    }
}
