//! The benchmark's tasks: which object kind each acts on and how it is phrased.

use crate::error::SimError;
use crate::objects::ObjectKind;
use serde::{Deserialize, Serialize};

#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Task {
    OpenDrawer,
    OpenCabinet,
    OpenMicrowave,
    PickupMug,
    PickupBowl,
    PickupBottle,
    PickupKettle,
    PickupPlate,
    OpenFridge,
    PickupCan,
    PickupCarton,
    PickupPan,
}

impl Task {
    /// Every task, the first eight in the order they were added (DROID folder dates follow this order).
    pub const ALL: [Task; 12] = [
        Task::OpenDrawer,
        Task::OpenCabinet,
        Task::OpenMicrowave,
        Task::PickupMug,
        Task::PickupBowl,
        Task::PickupBottle,
        Task::PickupKettle,
        Task::PickupPlate,
        Task::OpenFridge,
        Task::PickupCan,
        Task::PickupCarton,
        Task::PickupPan,
    ];

    /// Identifier used on the command line and in file names.
    pub fn id(self) -> &'static str {
        match self {
            Task::OpenDrawer => "open_drawer",
            Task::OpenCabinet => "open_cabinet",
            Task::OpenMicrowave => "open_microwave",
            Task::PickupMug => "pickup_mug",
            Task::PickupBowl => "pickup_bowl",
            Task::PickupBottle => "pickup_bottle",
            Task::PickupKettle => "pickup_kettle",
            Task::PickupPlate => "pickup_plate",
            Task::OpenFridge => "open_fridge",
            Task::PickupCan => "pickup_can",
            Task::PickupCarton => "pickup_carton",
            Task::PickupPan => "pickup_pan",
        }
    }

    /// The task label as RAAP's memory stores it (e.g. "open drawer").
    pub fn label(self) -> String {
        self.id().replace('_', " ")
    }

    /// A natural-language instruction (DROID's `language_instruction`).
    pub fn instruction(self) -> &'static str {
        match self {
            Task::OpenDrawer => "open the drawer",
            Task::OpenCabinet => "open the cabinet door",
            Task::OpenMicrowave => "open the microwave",
            Task::PickupMug => "pick up the mug",
            Task::PickupBowl => "pick up the bowl",
            Task::PickupBottle => "pick up the bottle",
            Task::PickupKettle => "pick up the kettle",
            Task::PickupPlate => "pick up the plate",
            Task::OpenFridge => "open the fridge",
            Task::PickupCan => "pick up the can",
            Task::PickupCarton => "pick up the box",
            Task::PickupPan => "pick up the pan",
        }
    }

    pub fn object(self) -> ObjectKind {
        match self {
            Task::OpenDrawer => ObjectKind::DrawerCabinet,
            Task::OpenCabinet => ObjectKind::DoorCabinet,
            Task::OpenMicrowave => ObjectKind::Microwave,
            Task::PickupMug => ObjectKind::Mug,
            Task::PickupBowl => ObjectKind::Bowl,
            Task::PickupBottle => ObjectKind::Bottle,
            Task::PickupKettle => ObjectKind::Kettle,
            Task::PickupPlate => ObjectKind::Plate,
            Task::OpenFridge => ObjectKind::Fridge,
            Task::PickupCan => ObjectKind::Can,
            Task::PickupCarton => ObjectKind::Carton,
            Task::PickupPan => ObjectKind::Pan,
        }
    }

    /// The object category (HOI4D-style name).
    pub fn category(self) -> &'static str {
        self.object().name()
    }

    pub fn is_pickup(self) -> bool {
        self.object().is_graspable()
    }

    /// Parses a comma-separated list of task ids (`all` for every task).
    pub fn parse_list(s: &str) -> Result<Vec<Task>, SimError> {
        if s.trim() == "all" {
            return Ok(Task::ALL.to_vec());
        }
        s.split(',').map(|t| t.trim().parse()).collect()
    }
}

impl std::str::FromStr for Task {
    type Err = SimError;
    fn from_str(s: &str) -> Result<Self, SimError> {
        Task::ALL.into_iter().find(|t| t.id() == s).ok_or_else(|| {
            SimError::UnknownTask(s.to_string(), Task::ALL.iter().map(|t| t.id()).collect::<Vec<_>>().join(", "))
        })
    }
}

impl std::fmt::Display for Task {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.id())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ids_round_trip_and_lists_parse() {
        for t in Task::ALL {
            assert_eq!(t.id().parse::<Task>().unwrap(), t);
        }
        assert_eq!(Task::parse_list("open_drawer, pickup_mug").unwrap(), vec![Task::OpenDrawer, Task::PickupMug]);
        assert_eq!(Task::parse_list("all").unwrap().len(), 12);
        let err = "fly".parse::<Task>().unwrap_err().to_string();
        assert!(err.contains("open_drawer"), "{err}");
        assert_eq!(Task::OpenMicrowave.label(), "open microwave");
    }
}
