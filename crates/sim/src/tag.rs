//! What a collider is, packed into rapier's `user_data`: its kind, the index of the thing it
//! belongs to, and the height band it occupies. Sensors filter ray casts by the band, and
//! collision events name what was hit from the kind and index — no side table to keep in
//! step with the collider set.

use rapier2d::prelude::Collider;

/// The kinds of things in the world.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord)]
pub enum Kind {
    Wall = 1,
    /// A closed doorway (index into the floor's doors).
    Door = 2,
    /// A furniture part (index into the floor's furniture).
    Furniture = 3,
    /// An elevator shaft (index into the building's elevators).
    Shaft = 4,
    /// A scenario obstacle (index into the world's obstacles).
    Obstacle = 5,
    Person = 6,
    Robot = 7,
}

impl Kind {
    fn from_u8(v: u8) -> Option<Kind> {
        Some(match v {
            1 => Kind::Wall,
            2 => Kind::Door,
            3 => Kind::Furniture,
            4 => Kind::Shaft,
            5 => Kind::Obstacle,
            6 => Kind::Person,
            7 => Kind::Robot,
            _ => return None,
        })
    }
}

/// A collider's identity and height band, metres above the floor.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Tag {
    pub kind: Kind,
    pub index: u32,
    pub bottom_m: f32,
    pub top_m: f32,
}

impl Tag {
    pub fn new(kind: Kind, index: usize, bottom_m: f64, top_m: f64) -> Tag {
        Tag {
            kind,
            index: index as u32,
            bottom_m: bottom_m as f32,
            top_m: top_m as f32,
        }
    }

    /// Walls and doors reach from the floor to the ceiling and beyond.
    pub fn full_height(kind: Kind, index: usize) -> Tag {
        Tag::new(kind, index, 0.0, f64::INFINITY)
    }

    pub fn encode(self) -> u128 {
        (self.kind as u128)
            | (u128::from(self.index) << 8)
            | (u128::from(self.bottom_m.to_bits()) << 40)
            | (u128::from(self.top_m.to_bits()) << 72)
    }

    pub fn decode(data: u128) -> Option<Tag> {
        Some(Tag {
            kind: Kind::from_u8((data & 0xff) as u8)?,
            index: ((data >> 8) & 0xffff_ffff) as u32,
            bottom_m: f32::from_bits(((data >> 40) & 0xffff_ffff) as u32),
            top_m: f32::from_bits(((data >> 72) & 0xffff_ffff) as u32),
        })
    }

    pub fn of(collider: &Collider) -> Option<Tag> {
        Tag::decode(collider.user_data)
    }

    /// Whether a horizontal plane at `z_m` cuts this band.
    pub fn contains(&self, z_m: f32) -> bool {
        self.bottom_m <= z_m && z_m <= self.top_m
    }

    /// Whether this band overlaps [`lo_m`, `hi_m`].
    pub fn overlaps(&self, lo_m: f32, hi_m: f32) -> bool {
        self.bottom_m <= hi_m && lo_m <= self.top_m
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tags_round_trip() {
        for tag in [
            Tag::new(Kind::Furniture, 1234, 0.71, 0.75),
            Tag::full_height(Kind::Wall, 0),
            Tag::new(Kind::Robot, u32::MAX as usize, 0.0, 1.0),
        ] {
            assert_eq!(Tag::decode(tag.encode()), Some(tag));
        }
        assert_eq!(Tag::decode(0), None);
        let top = Tag::new(Kind::Furniture, 0, 0.71, 0.75);
        assert!(!top.contains(0.3));
        assert!(top.overlaps(0.05, 1.5));
    }
}
