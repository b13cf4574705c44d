//! What a collider is, for segmentation and visibility: collider `user_data` carries
//! the class in the low byte and the instance (bunch or leaf index + 1) above it.

/// What a collider is, for segmentation and visibility.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Class {
    /// Nothing (a ray that hit nothing).
    None = 0,
    /// A robot link.
    Robot = 1,
    /// The harvesting tool.
    Tool = 2,
    /// A leaf.
    Leaf = 3,
    /// Berries of a bunch.
    Berries = 4,
    /// A bunch's peduncle.
    Peduncle = 5,
    /// Pergola wires and canes.
    Pergola = 6,
    /// The container.
    Container = 7,
    /// The ground.
    Ground = 8,
    /// A cane from a wire down to a bunch (instance: the bunch).
    Cane = 9,
    /// A tendril or thin stem.
    Tendril = 10,
}

impl Class {
    /// Class and instance from a collider's user data.
    pub fn decode(user_data: u128) -> (Class, u32) {
        let class = match (user_data & 0xff) as u8 {
            1 => Class::Robot,
            2 => Class::Tool,
            3 => Class::Leaf,
            4 => Class::Berries,
            5 => Class::Peduncle,
            6 => Class::Pergola,
            7 => Class::Container,
            8 => Class::Ground,
            9 => Class::Cane,
            10 => Class::Tendril,
            _ => Class::None,
        };
        (class, (user_data >> 8) as u32)
    }

    /// The segmentation instance of scene item `index` (bunches, leaves, canes,
    /// tendrils): instances count from 1, 0 is "no instance".
    pub fn instance_of(index: usize) -> u32 {
        index as u32 + 1
    }

    /// The `user_data` of a collider of this class and instance.
    pub(crate) fn encode(self, instance: u32) -> u128 {
        self as u128 | ((instance as u128) << 8)
    }
}
