//! The board: the latest message of every topic, and which of them arrived
//! in the current frame. Stages read typed inputs from it.

use std::collections::{BTreeMap, BTreeSet};

use crate::msg::{Msg, Topic, TopicMsg};

/// Latest message per topic.
#[derive(Default)]
pub struct Board {
    latest: BTreeMap<Topic, Msg>,
    this_frame: BTreeSet<Topic>,
}

impl Board {
    /// Start a new frame: every message becomes "from an earlier frame".
    pub fn begin_frame(&mut self) {
        self.this_frame.clear();
    }

    pub fn put(&mut self, msg: Msg) {
        let topic = msg.topic();
        self.this_frame.insert(topic);
        self.latest.insert(topic, msg);
    }

    /// The message of `topic`, if it arrived in this frame.
    pub fn current(&self, topic: Topic) -> Option<&Msg> {
        self.this_frame.contains(&topic).then(|| self.latest.get(&topic)).flatten()
    }

    /// The newest message of `topic`, from any frame.
    pub fn latest(&self, topic: Topic) -> Option<&Msg> {
        self.latest.get(&topic)
    }

    pub fn clear(&mut self) {
        self.latest.clear();
        self.this_frame.clear();
    }
}

/// Inputs a stage takes from the board. `Err(topic)` names a topic that
/// must be there and is not.
pub trait FromBoard: Sized {
    /// Every topic the input reads.
    fn topics() -> Vec<Topic>;
    /// The topics without which the stage cannot run.
    fn required_topics() -> Vec<Topic> {
        Self::topics()
    }
    fn from_board(board: &Board) -> Result<Self, Topic>;
}

/// This frame's message of a topic; the stage cannot run without it.
#[derive(Clone, Debug, PartialEq)]
pub struct Current<T>(pub T);

/// The newest message of a topic from any frame, if there has been one.
#[derive(Clone, Debug, PartialEq)]
pub struct Latest<T>(pub Option<T>);

impl<T: TopicMsg> FromBoard for Current<T> {
    fn topics() -> Vec<Topic> {
        vec![T::TOPIC]
    }
    fn from_board(board: &Board) -> Result<Self, Topic> {
        board.current(T::TOPIC).and_then(T::from_msg).cloned().map(Current).ok_or(T::TOPIC)
    }
}

impl<T: TopicMsg> FromBoard for Option<Current<T>> {
    fn topics() -> Vec<Topic> {
        vec![T::TOPIC]
    }
    fn required_topics() -> Vec<Topic> {
        Vec::new()
    }
    fn from_board(board: &Board) -> Result<Self, Topic> {
        Ok(board.current(T::TOPIC).and_then(T::from_msg).cloned().map(Current))
    }
}

impl<T: TopicMsg> FromBoard for Latest<T> {
    fn topics() -> Vec<Topic> {
        vec![T::TOPIC]
    }
    fn required_topics() -> Vec<Topic> {
        Vec::new()
    }
    fn from_board(board: &Board) -> Result<Self, Topic> {
        Ok(Latest(board.latest(T::TOPIC).and_then(T::from_msg).cloned()))
    }
}

impl FromBoard for () {
    fn topics() -> Vec<Topic> {
        Vec::new()
    }
    fn from_board(_: &Board) -> Result<Self, Topic> {
        Ok(())
    }
}

macro_rules! tuple_from_board {
    ($($name:ident),+) => {
        impl<$($name: FromBoard),+> FromBoard for ($($name,)+) {
            fn topics() -> Vec<Topic> {
                let mut t = Vec::new();
                $( t.extend($name::topics()); )+
                t
            }
            fn required_topics() -> Vec<Topic> {
                let mut t = Vec::new();
                $( t.extend($name::required_topics()); )+
                t
            }
            fn from_board(board: &Board) -> Result<Self, Topic> {
                Ok(($($name::from_board(board)?,)+))
            }
        }
    };
}
tuple_from_board!(A, B);
tuple_from_board!(A, B, C);
tuple_from_board!(A, B, C, D);

/// Outputs a stage writes.
pub trait IntoMsgs {
    fn topics() -> Vec<Topic>;
    fn into_msgs(self, out: &mut Vec<Msg>);
}

impl<T: TopicMsg> IntoMsgs for T {
    fn topics() -> Vec<Topic> {
        vec![T::TOPIC]
    }
    fn into_msgs(self, out: &mut Vec<Msg>) {
        out.push(self.into());
    }
}

impl<T: TopicMsg> IntoMsgs for Option<T> {
    fn topics() -> Vec<Topic> {
        vec![T::TOPIC]
    }
    fn into_msgs(self, out: &mut Vec<Msg>) {
        out.extend(self.map(Into::into));
    }
}

impl<T: TopicMsg> IntoMsgs for Vec<T> {
    fn topics() -> Vec<Topic> {
        vec![T::TOPIC]
    }
    fn into_msgs(self, out: &mut Vec<Msg>) {
        out.extend(self.into_iter().map(Into::into));
    }
}

macro_rules! tuple_into_msgs {
    ($($name:ident . $idx:tt),+) => {
        impl<$($name: IntoMsgs),+> IntoMsgs for ($($name,)+) {
            fn topics() -> Vec<Topic> {
                let mut t = Vec::new();
                $( t.extend($name::topics()); )+
                t
            }
            fn into_msgs(self, out: &mut Vec<Msg>) {
                $( self.$idx.into_msgs(out); )+
            }
        }
    };
}
tuple_into_msgs!(A.0, B.1);
tuple_into_msgs!(A.0, B.1, C.2);
tuple_into_msgs!(A.0, B.1, C.2, D.3);
