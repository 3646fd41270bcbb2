//! The toolkit's four setups × train/val/test, as `dex_ycb.py` defines them: which subjects,
//! which cameras and which sequences (by position 0–99 in a subject's sorted folder).

use super::{SEQUENCES_PER_SUBJECT, SERIALS, SUBJECTS};
use crate::part::Part;

/// A setup of the toolkit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Default)]
pub enum Setup {
    /// `s0`: seen subjects, views and objects (every fifth sequence held out).
    #[default]
    S0,
    /// `s1`: unseen subjects.
    S1,
    /// `s2`: unseen camera views.
    S2,
    /// `s3`: unseen grasped objects.
    S3,
}

/// The object groups (a subject's sequences `5g..5g+4` grasp one object) `s3` holds out for
/// validation, and for test.
pub const S3_VAL_GROUPS: [usize; 2] = [3, 19];
/// … for test.
pub const S3_TEST_GROUPS: [usize; 3] = [7, 11, 15];
/// Sequences per object group.
pub const SEQUENCES_PER_GROUP: usize = 5;

/// What one split holds: subjects and cameras (indices into [`SUBJECTS`] / [`SERIALS`]) and
/// the sequence positions, each in the toolkit's order.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Selection {
    /// Indices into [`SUBJECTS`].
    pub subjects: Vec<usize>,
    /// Indices into [`SERIALS`].
    pub serials: Vec<usize>,
    /// Positions in each subject's sorted sequence folders.
    pub sequences: Vec<usize>,
}

impl Setup {
    /// Every setup.
    pub const ALL: [Setup; 4] = [Setup::S0, Setup::S1, Setup::S2, Setup::S3];

    /// `s0` … `s3`.
    pub fn name(self) -> &'static str {
        match self {
            Setup::S0 => "s0",
            Setup::S1 => "s1",
            Setup::S2 => "s2",
            Setup::S3 => "s3",
        }
    }

    /// The setup named `s0` … `s3`.
    pub fn parse(name: &str) -> Option<Setup> {
        Setup::ALL.into_iter().find(|s| s.name() == name)
    }

    /// The subjects, cameras and sequences of `part`.
    pub fn selection(self, part: Part) -> Selection {
        let all_subjects: Vec<usize> = (0..SUBJECTS.len()).collect();
        let all_serials: Vec<usize> = (0..SERIALS.len()).collect();
        let sequences = |keep: &dyn Fn(usize) -> bool| -> Vec<usize> {
            (0..SEQUENCES_PER_SUBJECT).filter(|&i| keep(i)).collect()
        };
        let every = sequences(&|_| true);
        let held_out = |i: usize| i % 5 == 4;
        let group = |i: usize| i / SEQUENCES_PER_GROUP;
        let (subjects, serials, sequences) = match (self, part) {
            (Setup::S0, Part::Train) => (all_subjects, all_serials, sequences(&|i| !held_out(i))),
            (Setup::S0, Part::Val) => (vec![0, 1], all_serials, sequences(&held_out)),
            (Setup::S0, Part::Test) => ((2..10).collect(), all_serials, sequences(&held_out)),
            (Setup::S1, Part::Train) => (vec![0, 1, 2, 3, 4, 5, 9], all_serials, every),
            (Setup::S1, Part::Val) => (vec![6], all_serials, every),
            (Setup::S1, Part::Test) => (vec![7, 8], all_serials, every),
            (Setup::S2, Part::Train) => (all_subjects, (0..6).collect(), every),
            (Setup::S2, Part::Val) => (all_subjects, vec![6], every),
            (Setup::S2, Part::Test) => (all_subjects, vec![7], every),
            (Setup::S3, Part::Train) => (
                all_subjects,
                all_serials,
                sequences(&|i| {
                    !S3_VAL_GROUPS.contains(&group(i)) && !S3_TEST_GROUPS.contains(&group(i))
                }),
            ),
            (Setup::S3, Part::Val) => (
                all_subjects,
                all_serials,
                sequences(&|i| S3_VAL_GROUPS.contains(&group(i))),
            ),
            (Setup::S3, Part::Test) => (
                all_subjects,
                all_serials,
                sequences(&|i| S3_TEST_GROUPS.contains(&group(i))),
            ),
        };
        Selection {
            subjects,
            serials,
            sequences,
        }
    }
}

impl std::str::FromStr for Setup {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        Setup::parse(s).ok_or_else(|| format!("expected s0, s1, s2 or s3, got '{s}'"))
    }
}

impl std::fmt::Display for Setup {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Frames of a split with `n` frames per sequence.
    fn views(setup: Setup, part: Part) -> usize {
        let s = setup.selection(part);
        s.subjects.len() * s.serials.len() * s.sequences.len()
    }

    #[test]
    fn each_setup_covers_every_view_once_or_holds_some_out() {
        // s0, s2 and s3 split all 10 × 100 × 8 (subject, sequence, camera) views between their
        // three parts; s0's val and test together are the held-out fifth of every subject.
        for setup in [Setup::S2, Setup::S3] {
            let total: usize = Part::ALL.iter().map(|&p| views(setup, p)).sum();
            assert_eq!(total, 10 * 100 * 8, "{setup:?}");
        }
        assert_eq!(views(Setup::S0, Part::Train), 10 * 80 * 8);
        assert_eq!(
            views(Setup::S0, Part::Val) + views(Setup::S0, Part::Test),
            10 * 20 * 8
        );
        let s1 = Setup::S1;
        let subjects: usize = Part::ALL
            .iter()
            .map(|&p| s1.selection(p).subjects.len())
            .sum();
        assert_eq!(subjects, 10);
        let s3 = Setup::S3.selection(Part::Test).sequences;
        assert_eq!(s3[..5], [35, 36, 37, 38, 39]);
        assert_eq!(Setup::parse("s2"), Some(Setup::S2));
        assert_eq!(Setup::parse("s4"), None);
    }
}
