//! The HOPE-Net graph: 21 hand joints then 8 object-box corners, with the joint orders of the
//! datasets and the groupings used in evaluation (paper Figure 7).
//!
//! HOPE order: 0 wrist, then thumb, index, middle, ring, little, each MCP, PIP, DIP, TIP
//! (nodes 1–4 thumb … 17–20 little). Names as in dex-ycb. Nodes 21–28 are the box corners in
//! [`crate::CornerOrder::Binary`].

/// Hand joints per hand.
pub const NUM_HAND_JOINTS: usize = 21;
/// Object box corners.
pub const NUM_OBJECT_CORNERS: usize = 8;
/// Graph nodes: hand joints then object corners.
pub const NUM_NODES: usize = NUM_HAND_JOINTS + NUM_OBJECT_CORNERS;
/// The wrist, in HOPE order.
pub const WRIST: usize = 0;
/// The middle finger's MCP in HOPE order (HO-3D's scale reference bone is wrist → middle MCP).
pub const MIDDLE_MCP: usize = 9;

/// Joint names in HOPE order.
pub const HOPE_JOINT_NAMES: [&str; NUM_HAND_JOINTS] = [
    "wrist",
    "thumb_mcp",
    "thumb_pip",
    "thumb_dip",
    "thumb_tip",
    "index_mcp",
    "index_pip",
    "index_dip",
    "index_tip",
    "middle_mcp",
    "middle_pip",
    "middle_dip",
    "middle_tip",
    "ring_mcp",
    "ring_pip",
    "ring_dip",
    "ring_tip",
    "little_mcp",
    "little_pip",
    "little_dip",
    "little_tip",
];

/// FPHA's native order (Wrist, TMCP, IMCP, MMCP, RMCP, PMCP, TPIP, TDIP, TTIP, IPIP, …) to HOPE
/// order: `hope[k] = native[FPHA_TO_HOPE[k]]`.
pub const FPHA_TO_HOPE: [usize; NUM_HAND_JOINTS] = [
    0, 1, 6, 7, 8, 2, 9, 10, 11, 3, 12, 13, 14, 4, 15, 16, 17, 5, 18, 19, 20,
];

/// HO-3D's native order (wrist; index, middle, little, ring, thumb MCP/PIP/DIP; then the tips of
/// thumb, index, middle, ring, little) to HOPE order: `hope[k] = native[HO3D_TO_HOPE[k]]`.
pub const HO3D_TO_HOPE: [usize; NUM_HAND_JOINTS] = [
    0, 13, 14, 15, 16, 1, 2, 3, 17, 4, 5, 6, 18, 10, 11, 12, 19, 7, 8, 9, 20,
];

/// HO-3D's wrist → middle-MCP reference bone in its native order.
pub const HO3D_NATIVE_MIDDLE_MCP: usize = 4;

/// Bones of the hand in HOPE order (parent, child).
pub const HAND_BONES: [[usize; 2]; 20] = [
    [0, 1],
    [1, 2],
    [2, 3],
    [3, 4],
    [0, 5],
    [5, 6],
    [6, 7],
    [7, 8],
    [0, 9],
    [9, 10],
    [10, 11],
    [11, 12],
    [0, 13],
    [13, 14],
    [14, 15],
    [15, 16],
    [0, 17],
    [17, 18],
    [18, 19],
    [19, 20],
];

/// A finger, thumb to little.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Finger {
    /// Thumb.
    Thumb,
    /// Index finger.
    Index,
    /// Middle finger.
    Middle,
    /// Ring finger.
    Ring,
    /// Little finger.
    Little,
}

impl Finger {
    /// All fingers, thumb first.
    pub const ALL: [Finger; 5] = [
        Finger::Thumb,
        Finger::Index,
        Finger::Middle,
        Finger::Ring,
        Finger::Little,
    ];

    /// Lower-case name.
    pub fn name(self) -> &'static str {
        ["thumb", "index", "middle", "ring", "little"][self as usize]
    }

    /// The finger of a HOPE-order hand joint (`None` for the wrist and for object corners).
    pub fn of_joint(joint: usize) -> Option<Finger> {
        (1..NUM_HAND_JOINTS)
            .contains(&joint)
            .then(|| Finger::ALL[(joint - 1) / 4])
    }
}

/// The kind of a hand joint.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum JointType {
    /// The wrist.
    Wrist,
    /// Metacarpophalangeal joints (knuckles).
    Mcp,
    /// Proximal interphalangeal joints.
    Pip,
    /// Distal interphalangeal joints.
    Dip,
    /// Fingertips.
    Tip,
}

impl JointType {
    /// All joint types, wrist to tip.
    pub const ALL: [JointType; 5] = [
        JointType::Wrist,
        JointType::Mcp,
        JointType::Pip,
        JointType::Dip,
        JointType::Tip,
    ];

    /// Upper-case name as in the paper's Figure 7.
    pub fn name(self) -> &'static str {
        ["Wrist", "MCP", "PIP", "DIP", "TIP"][self as usize]
    }

    /// The type of a HOPE-order hand joint (`None` for object corners).
    pub fn of_joint(joint: usize) -> Option<JointType> {
        match joint {
            0 => Some(JointType::Wrist),
            1..NUM_HAND_JOINTS => Some(JointType::ALL[1 + (joint - 1) % 4]),
            _ => None,
        }
    }
}

/// Reorders one pose with `out[k] = native[index[k]]`.
pub fn reorder<T: Copy>(native: &[T], index: &[usize]) -> Vec<T> {
    index.iter().map(|&i| native[i]).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn groupings() {
        assert_eq!(Finger::of_joint(0), None);
        assert_eq!(Finger::of_joint(4), Some(Finger::Thumb));
        assert_eq!(Finger::of_joint(20), Some(Finger::Little));
        assert_eq!(Finger::of_joint(21), None);
        assert_eq!(JointType::of_joint(MIDDLE_MCP), Some(JointType::Mcp));
        assert_eq!(JointType::of_joint(8), Some(JointType::Tip));
        assert_eq!(JointType::of_joint(28), None);
        assert!(HOPE_JOINT_NAMES[MIDDLE_MCP] == "middle_mcp");
    }

    #[test]
    fn reorders_are_permutations_that_keep_the_wrist() {
        for idx in [FPHA_TO_HOPE, HO3D_TO_HOPE] {
            let mut sorted = idx;
            sorted.sort_unstable();
            assert_eq!(sorted, std::array::from_fn::<usize, 21, _>(|i| i));
            assert_eq!(idx[WRIST], 0);
        }
        // HO-3D's middle MCP (native 4) lands on HOPE's middle MCP.
        assert_eq!(HO3D_TO_HOPE[MIDDLE_MCP], HO3D_NATIVE_MIDDLE_MCP);
        let native: Vec<usize> = (0..21).collect();
        assert_eq!(reorder(&native, &FPHA_TO_HOPE)[2], 6);
    }

    #[test]
    fn bones_form_a_tree_rooted_at_the_wrist() {
        let mut parent = [usize::MAX; NUM_HAND_JOINTS];
        for [p, c] in HAND_BONES {
            assert_eq!(parent[c], usize::MAX, "joint {c} has two parents");
            parent[c] = p;
        }
        assert!(parent[1..].iter().all(|&p| p != usize::MAX));
    }
}
