//! Where an episode's world comes from: one fixed world, or a generated one
//! per episode drawn from a range of world seeds (`world = "generated"`).
//! The simulator asks its source at each `reset(seed)`, so the task, the
//! agent and the trainer never know the world changed.

use super::generate::{generate_world, GenerateError, GeneratorConfig};
use super::{World, WorldError};
use serde::{Deserialize, Serialize};

/// The world name that selects generated worlds.
pub const GENERATED: &str = "generated";

/// `[worlds]` of a run config: the generated worlds `world = "generated"`
/// plays, and the generator's ranges.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub struct WorldsConfig {
    /// World seeds `[start, end)` of the training worlds: episode seed `s`
    /// plays world `start + s % (end - start)`. Training episodes' seeds
    /// are hashes, so each draws a world uniformly; consecutive evaluation
    /// seeds walk through the range one world each.
    pub seeds: [u64; 2],
    /// World seeds `[start, end)` of the trainer's periodic evaluations
    /// (validation worlds, apart from `seeds` and from any test worlds).
    pub eval_seeds: [u64; 2],
    pub generator: GeneratorConfig,
}

impl Default for WorldsConfig {
    fn default() -> Self {
        Self {
            seeds: [0, 1000],
            eval_seeds: [100_000, 100_100],
            generator: GeneratorConfig::default(),
        }
    }
}

impl WorldsConfig {
    /// Checks the seed ranges and the generator; keys are named as in a run
    /// config (`worlds.seeds`, `worlds.generator.room_width`).
    pub fn validate(&self) -> Result<(), GenerateError> {
        for (key, r) in [
            ("worlds.seeds", self.seeds),
            ("worlds.eval_seeds", self.eval_seeds),
        ] {
            if r[0] >= r[1] {
                return Err(GenerateError::Config {
                    key: key.into(),
                    expected: "[start, end) world seeds with start < end".into(),
                    got: format!("{r:?}"),
                });
            }
        }
        self.generator
            .validate()
            .map_err(|e| e.in_table("worlds.generator"))
    }

    /// The world seed episode seed `episode_seed` plays.
    pub fn world_seed(&self, episode_seed: u64) -> u64 {
        let [start, end] = self.seeds;
        start + episode_seed % (end - start).max(1)
    }

    /// The same worlds config playing `eval_seeds` instead of `seeds`.
    pub fn for_evaluation(&self) -> WorldsConfig {
        WorldsConfig {
            seeds: self.eval_seeds,
            ..self.clone()
        }
    }
}

/// What a simulator draws its worlds from.
#[derive(Clone, Debug)]
pub enum WorldSource {
    /// The same world every episode.
    Fixed(Box<World>),
    /// A generated world per episode.
    Generated(Box<WorldsConfig>),
}

impl WorldSource {
    /// `generated`, a built-in world's name, or a world file's path.
    pub fn from_spec(spec: &str, worlds: &WorldsConfig) -> Result<WorldSource, WorldError> {
        if spec == GENERATED {
            worlds.validate()?;
            Ok(WorldSource::Generated(Box::new(worlds.clone())))
        } else {
            Ok(WorldSource::Fixed(Box::new(World::load(spec)?)))
        }
    }

    /// The world seed episode `episode_seed` plays (None for a fixed world).
    pub fn world_seed(&self, episode_seed: u64) -> Option<u64> {
        match self {
            WorldSource::Fixed(_) => None,
            WorldSource::Generated(w) => Some(w.world_seed(episode_seed)),
        }
    }

    /// The world episode `episode_seed` plays.
    pub fn world_for(&self, episode_seed: u64) -> Result<World, WorldError> {
        match self {
            WorldSource::Fixed(w) => Ok((**w).clone()),
            WorldSource::Generated(cfg) => Ok(generate_world(
                cfg.world_seed(episode_seed),
                &cfg.generator,
            )?),
        }
    }
}
