// Tests of gmap/kinematics/command.hpp: every text form, the JSON form, apply(), and every kind
// of bad command (the message must quote the text and list the accepted forms).
#include "gmap/kinematics/command.hpp"

#include <gtest/gtest.h>

#include <limits>
#include <string>

#include "error_check.hpp"

namespace {

using gmap::Command;
using gmap::CommandAction;
using gmap::PartKind;
using gmap::PartRef;
using gmap::PartSide;

struct Expect {
  const char* text;
  CommandAction action;
  PartRef part;
  bool relative;
  double value;
};

TEST(Command, TextForms) {
  const PartRef any{};
  const Expect cases[] = {
      {"open", CommandAction::open, any, false, 1.0},
      {"close", CommandAction::close, any, false, 0.0},
      {"Open the drawer to 40%",
       CommandAction::open,
       {PartKind::drawer, -1, PartSide::none},
       false,
       0.4},
      {"OPEN THE DRAWER TO 40 %",
       CommandAction::open,
       {PartKind::drawer, -1, PartSide::none},
       false,
       0.4},
      {"open the door", CommandAction::open, {PartKind::door, -1, PartSide::none}, false, 1.0},
      {"close the door", CommandAction::close, {PartKind::door, -1, PartSide::none}, false, 0.0},
      {"open door 1", CommandAction::open, {PartKind::door, 1, PartSide::none}, false, 1.0},
      {"open drawer 3 by 20%",
       CommandAction::open,
       {PartKind::drawer, 3, PartSide::none},
       true,
       0.2},
      {"close drawer 3 by 20%",
       CommandAction::close,
       {PartKind::drawer, 3, PartSide::none},
       true,
       -0.2},
      {"open part 2 to 50%", CommandAction::open, {PartKind::part, 2, PartSide::none}, false, 0.5},
      {"open part 2", CommandAction::open, {PartKind::part, 2, PartSide::none}, false, 1.0},
      {"open the left door", CommandAction::open, {PartKind::door, -1, PartSide::left}, false, 1.0},
      {"close the right door to 10%",
       CommandAction::close,
       {PartKind::door, -1, PartSide::right},
       false,
       0.1},
      {"open top drawer", CommandAction::open, {PartKind::drawer, -1, PartSide::top}, false, 1.0},
      {"open the bottom drawer 2 by 12.5%",
       CommandAction::open,
       {PartKind::drawer, 2, PartSide::bottom},
       true,
       0.125},
      {"open to 60%", CommandAction::open, any, false, 0.6},
      {"open 60%", CommandAction::open, any, false, 0.6},
      {"open by 10 percent", CommandAction::open, any, true, 0.1},
      {"close by 100%", CommandAction::close, any, true, -1.0},
      {"open door 40%", CommandAction::open, {PartKind::door, -1, PartSide::none}, false, 0.4},
      {"  open   the door to 0%.  ",
       CommandAction::open,
       {PartKind::door, -1, PartSide::none},
       false,
       0.0},
      {"open the door to 60%!",
       CommandAction::open,
       {PartKind::door, -1, PartSide::none},
       false,
       0.6},
      // As people say it (issue 20): the object's own name, "it", other verbs, amounts in words.
      {"open the fridge to 30%", CommandAction::open, any, false, 0.3},
      {"close the oven", CommandAction::close, any, false, 0.0},
      {"open the microwave", CommandAction::open, any, false, 1.0},
      {"open the storage furniture halfway", CommandAction::open, any, false, 0.5},
      {"open the fridge door to 30%",
       CommandAction::open,
       {PartKind::door, -1, PartSide::none},
       false,
       0.3},
      {"open the cabinet's left door",
       CommandAction::open,
       {PartKind::door, -1, PartSide::left},
       false,
       1.0},
      {"pull out the top drawer halfway",
       CommandAction::open,
       {PartKind::drawer, -1, PartSide::top},
       false,
       0.5},
      {"pull the drawer out",
       CommandAction::open,
       {PartKind::drawer, -1, PartSide::none},
       false,
       1.0},
      {"push the drawer in",
       CommandAction::close,
       {PartKind::drawer, -1, PartSide::none},
       false,
       0.0},
      {"push in drawer 2 by 10%",
       CommandAction::close,
       {PartKind::drawer, 2, PartSide::none},
       true,
       -0.1},
      {"slide out the bottom drawer",
       CommandAction::open,
       {PartKind::drawer, -1, PartSide::bottom},
       false,
       1.0},
      {"shut the door", CommandAction::close, {PartKind::door, -1, PartSide::none}, false, 0.0},
      {"push the door", CommandAction::close, {PartKind::door, -1, PartSide::none}, false, 0.0},
      {"open it fully", CommandAction::open, any, false, 1.0},
      {"close it completely", CommandAction::close, any, false, 0.0},
      {"open the door all the way",
       CommandAction::open,
       {PartKind::door, -1, PartSide::none},
       false,
       1.0},
      {"open the door a bit", CommandAction::open, {PartKind::door, -1, PartSide::none}, true, 0.2},
      {"close it a little", CommandAction::close, any, true, -0.2},
      {"close the safe slightly", CommandAction::close, any, true, -0.2},
      {"open it half way", CommandAction::open, any, false, 0.5},
  };
  for (const auto& c : cases) {
    SCOPED_TRACE(c.text);
    const Command cmd = Command::parse(c.text);
    EXPECT_EQ(cmd.action, c.action);
    EXPECT_EQ(cmd.part.kind, c.part.kind);
    EXPECT_EQ(cmd.part.index, c.part.index);
    EXPECT_EQ(cmd.part.side, c.part.side);
    EXPECT_EQ(cmd.part.specified(), c.part.kind != PartKind::any);
    EXPECT_EQ(cmd.relative, c.relative);
    EXPECT_DOUBLE_EQ(cmd.value, c.value);
  }
}

TEST(Command, JsonForms) {
  Command c = Command::parse(R"({"part": 2, "target": 0.4})");
  EXPECT_EQ(c.part.kind, PartKind::part);
  EXPECT_EQ(c.part.index, 2);
  EXPECT_FALSE(c.relative);
  EXPECT_DOUBLE_EQ(c.value, 0.4);
  c = Command::parse(R"(  { "action" : "Close", "part" : "left door" } )");
  EXPECT_EQ(c.action, CommandAction::close);
  EXPECT_EQ(c.part, (PartRef{PartKind::door, -1, PartSide::left}));
  EXPECT_DOUBLE_EQ(c.value, 0.0);
  c = Command::parse(R"({"part": "drawer 3", "delta": -0.25})");
  EXPECT_TRUE(c.relative);
  EXPECT_EQ(c.action, CommandAction::close);
  EXPECT_EQ(c.part, (PartRef{PartKind::drawer, 3, PartSide::none}));
  EXPECT_DOUBLE_EQ(c.value, -0.25);
  c = Command::parse(R"({"action": "open"})");
  EXPECT_DOUBLE_EQ(c.value, 1.0);
  EXPECT_FALSE(c.part.specified());
  c = Command::parse(R"({"target": 1e-1, "action": "open"})");
  EXPECT_DOUBLE_EQ(c.value, 0.1);
  c = Command::parse(R"({"part": "part 7", "target": 1})");
  EXPECT_EQ(c.part, (PartRef{PartKind::part, 7, PartSide::none}));
}

TEST(Command, ApplyClampsRelativeCommands) {
  EXPECT_DOUBLE_EQ(Command::parse("open by 20%").apply(0.5), 0.7);
  EXPECT_DOUBLE_EQ(Command::parse("open by 20%").apply(0.9), 1.0);
  EXPECT_DOUBLE_EQ(Command::parse("close by 20%").apply(0.1), 0.0);
  EXPECT_DOUBLE_EQ(Command::parse("close by 20%").apply(0.5), 0.3);
  EXPECT_DOUBLE_EQ(Command::parse("open to 40%").apply(0.9), 0.4);
  EXPECT_DOUBLE_EQ(Command::parse("close").apply(0.9), 0.0);
  EXPECT_THROW(Command::parse("open").apply(1.5), gmap::invalid_argument);
  EXPECT_THROW(Command::parse("open").apply(-0.1), gmap::invalid_argument);
  EXPECT_THROW(Command::parse("open").apply(std::numeric_limits<double>::quiet_NaN()),
               gmap::invalid_argument);
}

TEST(Command, BadCommandsThrowQuotingTheTextAndTheForms) {
  const char* bad[] = {
      "",
      "   ",
      "opened",
      "slide the drawer",
      "push out the drawer",
      "open the banana",
      "open the fridge to",
      "open it the door",
      "open it halfway please",
      "open the door a lot",
      "open the",
      "open the 40%",
      "open to",
      "open by",
      "open to 40",
      "open to forty percent",
      "open to 140%",
      "open to -10%",
      "open part",
      "open part two",
      "open part 2%",
      "open left",
      "open left cupboard",
      "open the door to 40% now",
      "open the door please",
      "open to 4.0.0%",
      "open door 1 2",
      "open %",
      "{",
      "{}",
      R"({"part": 2})",
      R"({"part": 2.5, "target": 0.4})",
      R"({"part": -1, "target": 0.4})",
      R"({"part": "window", "target": 0.4})",
      R"({"part": true, "target": 0.4})",
      R"({"target": 1.4})",
      R"({"target": "0.4"})",
      R"({"delta": -2})",
      R"({"target": 0.4, "delta": 0.1})",
      R"({"action": "push"})",
      R"({"action": 3})",
      R"({"target": 0.4, "target": 0.5})",
      R"({"color": "red", "target": 0.4})",
      R"({"target": [0.4]})",
      R"({"target": {"x": 1}})",
      R"({"target": 0.4} trailing)",
      R"({"target": 0.4,})",
      R"({"target" 0.4})",
      R"({"target": .4})",
      R"({"target": 1e})",
      R"({"action": "op\qen"})",
      R"({"action": "open)",
      R"({"target": nul})",
  };
  for (const char* text : bad) {
    SCOPED_TRACE(text);
    try {
      Command::parse(text);
      ADD_FAILURE() << "no throw";
    } catch (const gmap::invalid_argument& e) {
      const std::string m = e.what();
      EXPECT_EQ(m.rfind("[gmap] Command::parse: cannot parse \"" + std::string(text) + "\"", 0), 0u)
          << m;
      EXPECT_NE(m.find("accepted forms"), std::string::npos);
    }
  }
}

// A JSON number that double cannot hold is refused as out of range (not read as ±inf), for every
// key that takes a number.
TEST(Command, JsonNumberBeyondDoubleRangeIsRefused) {
  for (const char* text :
       {R"({"target": 1e400})", R"({"delta": -1e400})", R"({"part": 1e400, "target": 0.5})"}) {
    SCOPED_TRACE(text);
    const std::string num =
        std::string(text).find("-1e400") != std::string::npos ? "-1e400" : "1e400";
    gmap::test::expect_error([&] { Command::parse(text); }, "Command::parse",
                             std::string("cannot parse \"") + text + "\": JSON: the number " + num +
                                 " is out of range; accepted forms");
  }
}

TEST(Command, JsonNullAndBooleansAreRejectedAsValues) {
  EXPECT_THROW(Command::parse(R"({"target": null})"), gmap::invalid_argument);
  EXPECT_THROW(Command::parse(R"({"target": false})"), gmap::invalid_argument);
  EXPECT_THROW(Command::parse(R"({"part": null, "target": 0.5})"), gmap::invalid_argument);
}

}  // namespace

// Control bytes in a refused command are escaped in the message: a NUL used to cut what() before
// the list of accepted forms (found by the command fuzzer).
TEST(Command, ControlBytesAreEscapedInTheMessage) {
  const std::string text = std::string("opke\0\0\x01 n by -5%", 16);
  try {
    gmap::Command::parse(text);
    ADD_FAILURE() << "accepted";
  } catch (const gmap::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_NE(m.find("accepted forms"), std::string::npos) << m;
    EXPECT_NE(m.find("opke\\x00\\x00\\x01 n by -5%"), std::string::npos) << m;
  }
  EXPECT_EQ(gmap::detail::printable(std::string(300, 'a')).size(), 203u);  // cut with "..."
  EXPECT_EQ(gmap::detail::printable("tab\there\x7f"), "tab\\x09here\\x7f");
}
