// Loads protocol/vectors.json once (path fixed at build time by the Makefile).
#pragma once
#include <fstream>
#include <sstream>

#include "json_mini.h"

#ifndef VECTORS_PATH
#define VECTORS_PATH "protocol/vectors.json"
#endif

inline const json::Value& vectors() {
  static const json::Value v = [] {
    std::ifstream f(VECTORS_PATH);
    if (!f) throw std::runtime_error("cannot open " VECTORS_PATH);
    std::stringstream ss;
    ss << f.rdbuf();
    const std::string text = ss.str();
    return json::Parser(text).parse();
  }();
  return v;
}
