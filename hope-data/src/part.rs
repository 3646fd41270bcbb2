//! The parts of a split, shared by every dataset: HOPE's `.npy` files are named
//! `{images,points2d,points3d}-{train,val,test}.npy`.

/// A split part; file names use [`Part::name`].
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Part {
    /// Training.
    Train,
    /// Validation.
    Val,
    /// Test.
    Test,
}

impl Part {
    /// All parts in output order.
    pub const ALL: [Part; 3] = [Part::Train, Part::Val, Part::Test];

    /// The part named `train`, `val` or `test`.
    pub fn parse(name: &str) -> Option<Part> {
        Part::ALL.into_iter().find(|p| p.name() == name)
    }

    /// `train`, `val` or `test`.
    pub fn name(self) -> &'static str {
        match self {
            Part::Train => "train",
            Part::Val => "val",
            Part::Test => "test",
        }
    }
}
