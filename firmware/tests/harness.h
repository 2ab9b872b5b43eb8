// A tiny test harness: TEST(name) registers a case, CHECK* record failures.
#pragma once
#include <cmath>
#include <cstdio>
#include <functional>
#include <string>
#include <vector>

namespace harness {

struct Case {
  const char* name;
  std::function<void()> fn;
};

inline std::vector<Case>& registry() {
  static std::vector<Case> cases;
  return cases;
}

inline int& failures() {
  static int n = 0;
  return n;
}

struct Register {
  Register(const char* name, std::function<void()> fn) { registry().push_back({name, fn}); }
};

inline void fail(const char* file, int line, const std::string& what) {
  ++failures();
  std::fprintf(stderr, "%s:%d: FAIL %s\n", file, line, what.c_str());
}

}  // namespace harness

#define HARNESS_CAT2(a, b) a##b
#define HARNESS_CAT(a, b) HARNESS_CAT2(a, b)
#define TEST(name)                                                              \
  static void name();                                                           \
  static harness::Register HARNESS_CAT(reg_, name)(#name, name);                \
  static void name()

#define CHECK(cond)                                                             \
  do {                                                                          \
    if (!(cond)) harness::fail(__FILE__, __LINE__, #cond);                      \
  } while (0)

#define CHECK_EQ(a, b)                                                          \
  do {                                                                          \
    auto va_ = (a);                                                             \
    auto vb_ = (b);                                                             \
    if (!(va_ == vb_))                                                          \
      harness::fail(__FILE__, __LINE__,                                         \
                    std::string(#a " == " #b ": ") + std::to_string(va_) +      \
                        " vs " + std::to_string(vb_));                          \
  } while (0)

#define CHECK_NEAR(a, b, tol)                                                   \
  do {                                                                          \
    double va_ = (a), vb_ = (b);                                                \
    if (!(std::fabs(va_ - vb_) <= (tol)))                                       \
      harness::fail(__FILE__, __LINE__,                                         \
                    std::string(#a " ~= " #b ": ") + std::to_string(va_) +      \
                        " vs " + std::to_string(vb_));                          \
  } while (0)
