#pragma once
// Mutated copies of a valid input, for the loaders' robustness tests: a fixed-seed generator
// applies one to four edits drawn from what real damage and typos look like (a changed byte, a
// lost or repeated span, a file cut short, a number replaced by an extreme or a non-number).
#include <gtest/gtest.h>

#include <cctype>
#include <cstddef>
#include <exception>
#include <iterator>
#include <random>
#include <string>
#include <vector>

namespace hemo::test {

class Mutator {
 public:
  explicit Mutator(unsigned seed) : rng_(seed) {}

  std::string operator()(const std::string& valid) {
    std::string s = valid;
    const int edits = pick(1, 4);
    for (int e = 0; e < edits; ++e) {
      if (s.empty()) s.push_back('x');
      const std::size_t i = static_cast<std::size_t>(pick(0, static_cast<int>(s.size()) - 1));
      switch (pick(0, 5)) {
        case 0: s[i] = static_cast<char>(pick(0, 255)); break;
        case 1: s.erase(i, static_cast<std::size_t>(pick(1, 24))); break;
        case 2: s.insert(i, token()); break;
        case 3: replace_number(s); break;
        case 4: s.resize(i); break;
        default: {
          const std::size_t j = static_cast<std::size_t>(pick(0, static_cast<int>(s.size()) - 1));
          s.insert(i, s.substr(j, static_cast<std::size_t>(pick(1, 48))));
        }
      }
    }
    return s;
  }

 private:
  int pick(int lo, int hi) { return std::uniform_int_distribution<int>(lo, hi)(rng_); }
  std::string token() {
    static const std::string kTokens[] = {"nan", "inf", "-inf", "1e39", "-1", "0", "4294967295", "2147483648",
                                          "99999999999", "-2147483649", "1e-45", "", " ", "\n", "/", "//",
                                          "3.4e38", "-0", "0x10", "1,2", std::string(1, '\0'), "255",
                                          "65536", "{", "]", "\"", "true", "null"};
    return kTokens[static_cast<std::size_t>(pick(0, static_cast<int>(std::size(kTokens)) - 1))];
  }
  /// One run of digits (with sign, point, exponent) replaced by a token.
  void replace_number(std::string& s) {
    std::vector<std::pair<std::size_t, std::size_t>> runs;
    for (std::size_t i = 0; i < s.size();) {
      if ((s[i] >= '0' && s[i] <= '9') || (s[i] == '-' && i + 1 < s.size() && s[i + 1] >= '0' && s[i + 1] <= '9')) {
        std::size_t j = i + 1;
        while (j < s.size() && (std::isdigit(static_cast<unsigned char>(s[j])) || s[j] == '.' || s[j] == 'e' ||
                                s[j] == 'E' || s[j] == '+' || s[j] == '-'))
          ++j;
        runs.emplace_back(i, j - i);
        i = j;
      } else {
        ++i;
      }
    }
    if (runs.empty()) return;
    const auto [at, len] = runs[static_cast<std::size_t>(pick(0, static_cast<int>(runs.size()) - 1))];
    s.replace(at, len, token());
  }
  std::mt19937 rng_;
};

/// How many damaged inputs a loader took and refused.
struct Outcomes {
  int accepted = 0, refused = 0;
};

/// `trials` damaged copies of `valid`, each handed to try_one(damaged, trial), which checks what
/// it must of the outcome and returns whether the input was accepted. A throw is a failure.
template <class F>
Outcomes try_damaged(Mutator& mutate, const std::string& valid, int trials, F&& try_one) {
  Outcomes n;
  for (int trial = 0; trial < trials; ++trial) {
    const std::string damaged = mutate(valid);
    try {
      ++(try_one(damaged, trial) ? n.accepted : n.refused);
    } catch (const std::exception& e) {
      ADD_FAILURE() << "trial " << trial << " threw: " << e.what();
    }
  }
  return n;
}

}  // namespace hemo::test
