//! Train / val / test splits of FPHA sequences, as data.

use std::collections::HashMap;
use std::fmt;
use std::str::FromStr;

use crate::error::{DataError, Result};
use crate::fpha::index::SequenceKey;
use crate::fpha::parse::ActionSplitFile;
pub use crate::part::Part;

/// HOPE-Net's split (the official `make_data.py`): sequence 1 is validation …
pub const HOPE_VAL_SEQ: u32 = 1;
/// … sequence 3 is test, every other sequence is training.
pub const HOPE_TEST_SEQ: u32 = 3;
/// The cross-subject protocol trains on these subjects and tests on the others.
pub const CROSS_SUBJECT_TRAIN: [u32; 3] = [1, 3, 4];

/// Which split scheme; parsed from `hope`, `action` or `cross-subject`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum SplitKind {
    /// [`HOPE_VAL_SEQ`] / [`HOPE_TEST_SEQ`].
    #[default]
    Hope,
    /// `data_split_action_recognition.txt` (train / test).
    Action,
    /// [`CROSS_SUBJECT_TRAIN`] (train / test).
    CrossSubject,
}

impl SplitKind {
    /// CLI names.
    pub const ALL: [SplitKind; 3] = [SplitKind::Hope, SplitKind::Action, SplitKind::CrossSubject];

    /// CLI name.
    pub fn name(self) -> &'static str {
        match self {
            SplitKind::Hope => "hope",
            SplitKind::Action => "action",
            SplitKind::CrossSubject => "cross-subject",
        }
    }
}

impl fmt::Display for SplitKind {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

impl FromStr for SplitKind {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, String> {
        SplitKind::ALL
            .into_iter()
            .find(|k| k.name() == s)
            .ok_or_else(|| format!("unknown split '{s}': expected hope, action or cross-subject"))
    }
}

/// A split ready to assign sequences.
#[derive(Debug, Clone)]
pub enum Split {
    /// HOPE-Net's.
    Hope,
    /// From the action-recognition file: sequence → part.
    Action(HashMap<(String, String, u32), Part>),
    /// Cross-subject.
    CrossSubject,
}

impl Split {
    /// Builds a split; `action` needs the parsed action-recognition file.
    pub fn new(kind: SplitKind, action_file: Option<&ActionSplitFile>) -> Result<Self> {
        Ok(match kind {
            SplitKind::Hope => Split::Hope,
            SplitKind::CrossSubject => Split::CrossSubject,
            SplitKind::Action => {
                let file = action_file.ok_or_else(|| {
                    DataError::invalid(
                        crate::fpha::index::ACTION_SPLIT_FILE,
                        "the action split needs this file",
                    )
                })?;
                let mut map = HashMap::new();
                for (key, _) in &file.train {
                    map.insert(key.clone(), Part::Train);
                }
                for (key, _) in &file.test {
                    map.insert(key.clone(), Part::Test);
                }
                Split::Action(map)
            }
        })
    }

    /// The part of a sequence (`None`: not in this split).
    pub fn part(&self, key: &SequenceKey) -> Option<Part> {
        match self {
            Split::Hope => Some(match key.seq {
                HOPE_VAL_SEQ => Part::Val,
                HOPE_TEST_SEQ => Part::Test,
                _ => Part::Train,
            }),
            Split::CrossSubject => Some(if CROSS_SUBJECT_TRAIN.contains(&key.subject) {
                Part::Train
            } else {
                Part::Test
            }),
            Split::Action(map) => map
                .get(&(key.subject_name(), key.action.clone(), key.seq))
                .copied(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rules() {
        let k = |subject, seq| SequenceKey {
            subject,
            action: "put_salt".into(),
            seq,
        };
        assert_eq!(Split::Hope.part(&k(2, 1)), Some(Part::Val));
        assert_eq!(Split::Hope.part(&k(2, 3)), Some(Part::Test));
        assert_eq!(Split::Hope.part(&k(2, 4)), Some(Part::Train));
        assert_eq!(Split::CrossSubject.part(&k(3, 1)), Some(Part::Train));
        assert_eq!(Split::CrossSubject.part(&k(2, 1)), Some(Part::Test));
        let file = ActionSplitFile {
            train: vec![(("Subject_2".into(), "put_salt".into(), 4), 7)],
            test: vec![],
        };
        let s = Split::new(SplitKind::Action, Some(&file)).unwrap();
        assert_eq!(s.part(&k(2, 4)), Some(Part::Train));
        assert_eq!(s.part(&k(2, 5)), None);
        assert!(Split::new(SplitKind::Action, None).is_err());
        assert_eq!(
            "cross-subject".parse::<SplitKind>().unwrap(),
            SplitKind::CrossSubject
        );
    }
}
