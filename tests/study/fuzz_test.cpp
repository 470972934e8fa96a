// Hostile study files (issue "Hardening" 2): thousands of mutated study
// texts through the parser, the validator and scenario generation. Each
// must either be accepted or end in InputError with a message; nothing else
// may escape (no crash, no other exception, no unbounded allocation: the
// sanitizer build runs this too).
#include <gtest/gtest.h>

#include <chrono>
#include <fstream>
#include <sstream>

#include "slipbench/study/default_study.hpp"
#include "slipbench/study/sampling.hpp"
#include "slipbench/util/rng.hpp"

using namespace slipbench;

namespace {

std::string read(const std::string& p) {
  std::ifstream in(p);
  std::stringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

const char* kNasty[] = {"nan",
                        "inf",
                        "-inf",
                        "1e308",
                        "-1e308",
                        "1e-320",
                        "0",
                        "-0",
                        "-1",
                        "999999999999999999999",
                        "1e15",
                        "uniform(",
                        "uniform(1,)",
                        "choice()",
                        "grid(1,2",
                        "normal(0, -1)",
                        "loguniform(-1, 1)",
                        "truncnormal(0,1,2,1)",
                        "choice(choice(1))",
                        ")))(((",
                        "\"",
                        "'",
                        "=",
                        "[",
                        "]",
                        "#",
                        ";",
                        "uniform(1e308, inf)",
                        "1,5",
                        "0x10",
                        "  ",
                        "\t",
                        "é",
                        "\xff\xfe"};

std::string mutate(const std::string& base, Stream& g) {
  std::string s = base;
  const int n = 1 + static_cast<int>(g.next() % 4);
  for (int k = 0; k < n; ++k) {
    const std::size_t len = s.size();
    const std::size_t at = len ? g.next() % len : 0;
    switch (g.next() % 8) {
      case 0:  // random byte
        if (len) s[at] = static_cast<char>(g.next() % 256);
        break;
      case 1:  // delete a span
        if (len) s.erase(at, 1 + g.next() % 20);
        break;
      case 2:  // truncate
        s.resize(at);
        break;
      case 3:  // a nasty token after an '='
      {
        const auto eq = s.find('=', at);
        if (eq != std::string::npos) {
          const auto nl = s.find('\n', eq);
          s.replace(eq + 1, (nl == std::string::npos ? s.size() : nl) - eq - 1,
                    std::string(" ") + kNasty[g.next() % (sizeof kNasty / sizeof *kNasty)]);
        }
        break;
      }
      case 4:  // duplicate a line
      {
        const auto b = s.rfind('\n', at);
        const auto e = s.find('\n', at);
        if (b != std::string::npos && e != std::string::npos) s.insert(e, s.substr(b, e - b));
        break;
      }
      case 5:  // an unknown key or section
        s.insert(at, g.next() % 2 ? "\n[bogus]\nx = 1\n" : "\nnosuchkey = 3\n");
        break;
      case 6:  // enormous run counts and seeds
        s += g.next() % 2 ? "\n[study]\nruns = 1e12\n" : "\n[study]\nseed = -5\n";
        break;
      default:  // swap two characters
        if (len > 1) std::swap(s[at], s[(at + 7) % len]);
        break;
    }
  }
  return s;
}

}  // namespace

TEST(Fuzz, MutatedStudyFilesEndInInputErrorOrAreValid) {
  const std::string dir = std::string(SLIPBENCH_TEST_DATA) + "/../../studies/";
  const std::vector<std::string> bases = {default_study_text(), read(dir + "custom_example.ini"),
                                          read(dir + "paper_fillet.ini"),
                                          read(dir + "eps_scan.ini"), read(dir + "tikhonov.ini")};
  Stream g(12345);
  int accepted = 0, rejected = 0;
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 20000; ++i) {
    const std::string text = mutate(bases[i % bases.size()], g);
    try {
      StudyFile f = parse_study_text(text, "fuzz");
      if (g.next() % 3 == 0) apply_override(f, "controller.v_star=" + std::string(kNasty[i % 10]));
      const Study st = make_study(f);
      ASSERT_LE(st.total_runs(), 1000000000L);
      for (long k : {0L, st.total_runs() - 1, st.total_runs() / 2}) {
        try {
          (void)scenario_for(st, k);
        } catch (const InputError&) {  // a draw the key rejects: invalid_scenario
        }
      }
      ++accepted;
    } catch (const InputError& e) {
      ++rejected;
      const std::string m = e.what();
      EXPECT_FALSE(m.empty());
      EXPECT_EQ(m.find('\n'), std::string::npos) << "one line: " << m;
    } catch (const std::exception& e) {
      ADD_FAILURE() << "mutation " << i << " escaped as " << typeid(e).name() << ": " << e.what()
                    << "\n--- text ---\n"
                    << text;
    }
  }
  const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  std::printf("fuzz: %d mutated study files, %d accepted, %d rejected, %.2f s\n",
              accepted + rejected, accepted, rejected, s);
  EXPECT_GT(rejected, 5000);
  EXPECT_GT(accepted, 250);
}

// Deep --set chains: thousands of overrides applied one after another to one
// study (random keys, nasty and ordinary values, malformed assignments),
// validated every few steps. Each override and each validation either
// succeeds or throws a one-line InputError.
TEST(Fuzz, DeepSetChainsEndInInputErrorOrAreValid) {
  const std::vector<KeyInfo>& keys = study_keys();
  const char* kOrdinary[] = {"0.05",
                             "1",
                             "2",
                             "0",
                             "1e-6",
                             "uniform(0.02, 0.08)",
                             "choice(0, 1e-9)",
                             "rhombus",
                             "circle",
                             "spline",
                             "sundials",
                             "true",
                             "false",
                             "300"};
  const std::vector<std::string> kMalformed = {"",
                                               "=",
                                               "a",
                                               "a.b",
                                               "study.runs==3",
                                               "..=..",
                                               ".=1",
                                               "contact.=1",
                                               ".eps=1",
                                               std::string(10000, 'k') + "=1",
                                               "contact.eps=" + std::string(1 << 20, '9'),
                                               "contact.eps=1\n[study]\nruns=5",
                                               "[contact].eps=1"};
  Stream g(777);
  StudyFile f = parse_study_text(default_study_text(), "<default study>");
  long applied = 0, refused = 0, valid = 0, invalid = 0;
  auto one_line = [](const InputError& e) {
    const std::string m = e.what();
    EXPECT_FALSE(m.empty());
    EXPECT_EQ(m.find('\n'), std::string::npos) << m;
    EXPECT_LE(m.size(), 1100u) << m.substr(0, 200);
  };
  for (int i = 0; i < 20000; ++i) {
    // Chains 400 deep, each from the default study (one long chain soon
    // sets both stiffness forms and stays invalid for good).
    if (i % 400 == 0) f = parse_study_text(default_study_text(), "<default study>");
    std::string a;
    if (g.next() % 10 == 0) {
      a = kMalformed[g.next() % kMalformed.size()];
    } else {
      // contact.D/G rarely: either one makes the default study (which sets
      // eps) invalid for the rest of the chain.
      const KeyInfo* kp = &keys[g.next() % keys.size()];
      while ((kp->name == "contact.D" || kp->name == "contact.G") && g.next() % 20 != 0)
        kp = &keys[g.next() % keys.size()];
      const KeyInfo& k = *kp;
      a = k.name + "=" +
          (g.next() % 3 == 0 ? kNasty[g.next() % (sizeof kNasty / sizeof *kNasty)]
                             : kOrdinary[g.next() % (sizeof kOrdinary / sizeof *kOrdinary)]);
    }
    try {
      apply_override(f, a);
      ++applied;
    } catch (const InputError& e) {
      ++refused;
      one_line(e);
    }
    if (i % 20 == 19) {
      try {
        const Study st = make_study(f);
        ASSERT_LE(st.total_runs(), 1000000000L);
        try {
          (void)scenario_for(st, st.total_runs() - 1);
        } catch (const InputError& e) {
          one_line(e);
        }
        ++valid;
      } catch (const InputError& e) {
        ++invalid;
        one_line(e);
      }
    }
  }
  std::printf(
      "fuzz: --set chain of 20000 overrides: %ld applied, %ld refused; %ld validations: "
      "%ld valid, %ld refused\n",
      applied, refused, valid + invalid, valid, invalid);
  EXPECT_GT(refused, 1000);
  EXPECT_GT(applied, 10000);
  EXPECT_GT(invalid, 500);
  // An ordinary chain 10000 deep stays valid and the last value wins.
  StudyFile h = parse_study_text(default_study_text(), "<default study>");
  for (int i = 0; i < 10000; ++i) {
    apply_override(h, "controller.v_star=" + std::to_string(0.02 + 1e-6 * i));
    apply_override(h, "contact.eps=" + std::to_string(i % 7) + "e-9");
  }
  const Study st = make_study(h);
  const Scenario sc = scenario_for(st, 0);
  EXPECT_DOUBLE_EQ(sc.controller.v_star, 0.02 + 1e-6 * 9999);
  EXPECT_DOUBLE_EQ(sc.contact.eps, 3e-9);  // 9999 mod 7 = 3
}

// The output grid is bounded: t_end / output_dt beyond 1e6 samples is
// refused before anything runs (the unbounded trajectory of the fuzz
// finding t_end = 1e308), and when laps set t_end the run is
// invalid_scenario.
TEST(Fuzz, OutputGridIsBounded) {
  for (const char* set : {"sim.t_end=1e308", "sim.output_dt=1e-300", "sim.t_end=1e12"}) {
    StudyFile f = parse_study_text("[sim]\nt_end = 60\n", "x.ini");
    apply_override(f, set);
    EXPECT_THROW((void)make_study(f), InputError) << set;
  }
  StudyFile ok = parse_study_text("[sim]\nt_end = 100000\noutput_dt = 0.1\n", "x.ini");
  EXPECT_NO_THROW((void)make_study(ok));  // exactly 1e6 samples
}
