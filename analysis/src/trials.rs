//! One robot skewering trial and its vocabulary: the 16 foods of the SPANet study (with the
//! dataset's own spellings), the paper's visual groups, the three environments and the six
//! actions (fork pitch VS / TV / TA times fork roll 0 / 90 deg, in SPANet's output order).

use std::fmt;

/// One of the 16 foods of the study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Food {
    /// apple
    Apple,
    /// banana
    Banana,
    /// bell pepper (the dataset's `pepper`)
    BellPepper,
    /// broccoli
    Broccoli,
    /// cantaloupe
    Cantaloupe,
    /// carrot
    Carrot,
    /// cauliflower
    Cauliflower,
    /// celery
    Celery,
    /// cherry tomato (the dataset's `tomato`)
    CherryTomato,
    /// grape (the dataset's `grape` and `red_grape`, pooled)
    Grape,
    /// honeydew
    Honeydew,
    /// kale
    Kale,
    /// kiwi
    Kiwi,
    /// lettuce
    Lettuce,
    /// spinach
    Spinach,
    /// strawberry
    Strawberry,
}

/// How a food name was understood.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FoodName {
    /// One of the 16 foods.
    Known(Food),
    /// In the published dataset but not one of the 16 foods of the study (left out).
    Extra(&'static str),
    /// Not a food name at all.
    Unknown,
}

/// Foods in the published trials that are not among the study's 16.
pub const EXTRA_FOODS: &[&str] = &["pineapple"];

impl Food {
    /// All 16, alphabetically.
    pub const ALL: [Food; 16] = [
        Food::Apple,
        Food::Banana,
        Food::BellPepper,
        Food::Broccoli,
        Food::Cantaloupe,
        Food::Carrot,
        Food::Cauliflower,
        Food::Celery,
        Food::CherryTomato,
        Food::Grape,
        Food::Honeydew,
        Food::Kale,
        Food::Kiwi,
        Food::Lettuce,
        Food::Spinach,
        Food::Strawberry,
    ];

    /// The project's name: snake case, as in `config/food_success_rates.yaml`.
    pub fn name(self) -> &'static str {
        match self {
            Food::Apple => "apple",
            Food::Banana => "banana",
            Food::BellPepper => "bell_pepper",
            Food::Broccoli => "broccoli",
            Food::Cantaloupe => "cantaloupe",
            Food::Carrot => "carrot",
            Food::Cauliflower => "cauliflower",
            Food::Celery => "celery",
            Food::CherryTomato => "cherry_tomato",
            Food::Grape => "grape",
            Food::Honeydew => "honeydew",
            Food::Kale => "kale",
            Food::Kiwi => "kiwi",
            Food::Lettuce => "lettuce",
            Food::Spinach => "spinach",
            Food::Strawberry => "strawberry",
        }
    }

    /// Reads a food name: the project's (`bell_pepper`), the paper's (`bell pepper`,
    /// `Cherry Tomato`) or the dataset's (`pepper`, `tomato`, `red_grape`); case, spaces
    /// and hyphens do not matter.
    pub fn parse(name: &str) -> FoodName {
        let norm: String = name
            .trim()
            .chars()
            .map(|c| match c {
                ' ' | '-' => '_',
                c => c.to_ascii_lowercase(),
            })
            .collect();
        let alias = match norm.as_str() {
            "pepper" => Some(Food::BellPepper),
            "tomato" => Some(Food::CherryTomato),
            "red_grape" => Some(Food::Grape),
            _ => None,
        };
        if let Some(f) = alias.or_else(|| Food::ALL.into_iter().find(|f| f.name() == norm)) {
            return FoodName::Known(f);
        }
        match EXTRA_FOODS.iter().find(|e| **e == norm) {
            Some(e) => FoodName::Extra(e),
            None => FoodName::Unknown,
        }
    }

    /// The accepted names, for messages: the 16 and the dataset's spellings.
    pub fn known_names() -> String {
        let names: Vec<&str> = Food::ALL.iter().map(|f| f.name()).collect();
        format!(
            "{} (also the dataset's pepper, tomato, red_grape; spaces or hyphens for underscores)",
            names.join(", ")
        )
    }

    /// The paper's visual group, if it has one (banana and kiwi have none).
    pub fn group(self) -> Option<Group> {
        Group::ALL.into_iter().find(|g| g.foods().contains(&self))
    }
}

impl fmt::Display for Food {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// The visual groups of the paper's generalisation study.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Group {
    /// celery, carrot, apple, bell pepper
    Long,
    /// cantaloupe, honeydew
    Flat,
    /// strawberry, cherry tomato, grape
    NonFlat,
    /// lettuce, spinach, kale, cauliflower, broccoli
    Leafy,
}

impl Group {
    /// All four, in the paper's order.
    pub const ALL: [Group; 4] = [Group::Long, Group::Flat, Group::NonFlat, Group::Leafy];

    /// The group's name (`non_flat` for non-flat).
    pub fn name(self) -> &'static str {
        match self {
            Group::Long => "long",
            Group::Flat => "flat",
            Group::NonFlat => "non_flat",
            Group::Leafy => "leafy",
        }
    }

    /// Reads `long`, `flat`, `non_flat` (or `non-flat`, `nonflat`), `leafy`.
    pub fn parse(name: &str) -> Option<Group> {
        match name.trim().to_ascii_lowercase().replace('-', "_").as_str() {
            "long" => Some(Group::Long),
            "flat" => Some(Group::Flat),
            "non_flat" | "nonflat" => Some(Group::NonFlat),
            "leafy" => Some(Group::Leafy),
            _ => None,
        }
    }

    /// Its foods.
    pub fn foods(self) -> &'static [Food] {
        match self {
            Group::Long => &[Food::Celery, Food::Carrot, Food::Apple, Food::BellPepper],
            Group::Flat => &[Food::Cantaloupe, Food::Honeydew],
            Group::NonFlat => &[Food::Strawberry, Food::CherryTomato, Food::Grape],
            Group::Leafy => &[
                Food::Lettuce,
                Food::Spinach,
                Food::Kale,
                Food::Cauliflower,
                Food::Broccoli,
            ],
        }
    }
}

impl fmt::Display for Group {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Where the item lay (`feeding_msgs/FoodItem` constants 1..3).
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Environment {
    /// Nothing around the item.
    Isolated,
    /// Near the plate's rim or leaning on another item.
    Wall,
    /// On top of other food (the dataset's `lettuce`).
    Stack,
}

impl Environment {
    /// The three, in the paper's order.
    pub const ALL: [Environment; 3] =
        [Environment::Isolated, Environment::Wall, Environment::Stack];

    /// `isolated`, `wall`, `stack`.
    pub fn name(self) -> &'static str {
        match self {
            Environment::Isolated => "isolated",
            Environment::Wall => "wall",
            Environment::Stack => "stack",
        }
    }

    /// From `feeding_msgs/FoodItem`'s constant (1 ISOLATED, 2 WALL, 3 STACK).
    pub fn from_msg(value: u8) -> Option<Environment> {
        match value {
            1 => Some(Environment::Isolated),
            2 => Some(Environment::Wall),
            3 => Some(Environment::Stack),
            _ => None,
        }
    }
}

impl fmt::Display for Environment {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Fork pitch: how the fork approaches.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Pitch {
    /// Vertical skewer.
    Vs,
    /// Tilted-vertical.
    Tv,
    /// Tilted-angled.
    Ta,
}

impl Pitch {
    /// The three, in SPANet's order.
    pub const ALL: [Pitch; 3] = [Pitch::Vs, Pitch::Tv, Pitch::Ta];

    /// `VS`, `TV`, `TA`.
    pub fn name(self) -> &'static str {
        match self {
            Pitch::Vs => "VS",
            Pitch::Tv => "TV",
            Pitch::Ta => "TA",
        }
    }
}

/// Fork roll against the item's skewering axis.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub enum Roll {
    /// Tines along the axis.
    R0,
    /// Tines across the axis.
    R90,
}

impl Roll {
    /// Both.
    pub const ALL: [Roll; 2] = [Roll::R0, Roll::R90];

    /// `0` or `90`.
    pub fn name(self) -> &'static str {
        match self {
            Roll::R0 => "0",
            Roll::R90 => "90",
        }
    }
}

/// One of the six actions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash)]
pub struct Action {
    /// Pitch.
    pub pitch: Pitch,
    /// Roll.
    pub roll: Roll,
}

impl Action {
    /// The six, in SPANet's output order (`AcquisitionTarget` constants 0..5).
    pub const ALL: [Action; 6] = [
        Action::new(Pitch::Vs, Roll::R0),
        Action::new(Pitch::Vs, Roll::R90),
        Action::new(Pitch::Tv, Roll::R0),
        Action::new(Pitch::Tv, Roll::R90),
        Action::new(Pitch::Ta, Roll::R0),
        Action::new(Pitch::Ta, Roll::R90),
    ];

    /// The action of a pitch and a roll.
    pub const fn new(pitch: Pitch, roll: Roll) -> Self {
        Self { pitch, roll }
    }

    /// From `feeding_msgs/AcquisitionTarget`'s constant (0 VS0 .. 5 TA90).
    pub fn from_msg(value: u8) -> Option<Action> {
        Action::ALL.get(usize::from(value)).copied()
    }

    /// `VS0`, ..., `TA90`.
    pub fn name(self) -> String {
        format!("{}{}", self.pitch.name(), self.roll.name())
    }
}

/// Where a trial came from, for messages about it.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Source {
    /// Line of a CSV file (1-based).
    Line(usize),
    /// Message of a bag (1-based, counting the trial messages).
    Message(u64),
}

/// One skewering attempt.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Trial {
    /// The food.
    pub food: Food,
    /// Where it lay.
    pub environment: Environment,
    /// What the fork did.
    pub action: Action,
    /// Food on the fork (and still there 5 s after the lift).
    pub success: bool,
    /// Where the record came from.
    pub source: Source,
}

#[cfg(test)]
mod tests {
    #![allow(clippy::unwrap_used, clippy::expect_used, clippy::panic)]

    use super::*;

    #[test]
    fn food_names_in_every_spelling() {
        assert_eq!(Food::parse("pepper"), FoodName::Known(Food::BellPepper));
        assert_eq!(
            Food::parse("Bell Pepper"),
            FoodName::Known(Food::BellPepper)
        );
        assert_eq!(
            Food::parse("bell_pepper"),
            FoodName::Known(Food::BellPepper)
        );
        assert_eq!(
            Food::parse("cherry-tomato"),
            FoodName::Known(Food::CherryTomato)
        );
        assert_eq!(Food::parse("tomato"), FoodName::Known(Food::CherryTomato));
        assert_eq!(Food::parse("red_grape"), FoodName::Known(Food::Grape));
        assert_eq!(Food::parse(" kiwi "), FoodName::Known(Food::Kiwi));
        assert_eq!(Food::parse("pineapple"), FoodName::Extra("pineapple"));
        assert_eq!(Food::parse("durian"), FoodName::Unknown);
        for f in Food::ALL {
            assert_eq!(Food::parse(f.name()), FoodName::Known(f));
        }
    }

    #[test]
    fn groups_partition_fourteen_foods() {
        let grouped: Vec<Food> = Group::ALL.iter().flat_map(|g| g.foods().to_vec()).collect();
        assert_eq!(grouped.len(), 14);
        assert_eq!(Food::Banana.group(), None);
        assert_eq!(Food::Kiwi.group(), None);
        assert_eq!(Food::Grape.group(), Some(Group::NonFlat));
        assert_eq!(Group::parse("non-flat"), Some(Group::NonFlat));
        assert_eq!(Group::parse("round"), None);
    }

    #[test]
    fn action_indices_follow_spanet() {
        assert_eq!(Action::from_msg(0).unwrap().name(), "VS0");
        assert_eq!(Action::from_msg(3).unwrap().name(), "TV90");
        assert_eq!(Action::from_msg(5).unwrap().name(), "TA90");
        assert_eq!(Action::from_msg(6), None);
        assert_eq!(Environment::from_msg(0), None);
        assert_eq!(Environment::from_msg(3), Some(Environment::Stack));
    }
}
