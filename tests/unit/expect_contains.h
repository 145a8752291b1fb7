// EXPECT_CONTAINS(text, part): a GoogleTest expectation that `part` occurs in `text`, printing the
// whole text when it does not (error messages, summaries). Shared so that the test sources can
// be compiled together (tests/CMakeLists.txt, unity batches).
#pragma once
#include <gtest/gtest.h>

#include <string>

#define EXPECT_CONTAINS(haystack, needle) \
  EXPECT_NE(std::string(haystack).find(needle), std::string::npos) << "message: " << (haystack)
