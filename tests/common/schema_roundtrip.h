// Parse(Dump(c)) == c over random valid values of a config struct, through the YAML text.
#pragma once

#include <gtest/gtest.h>

#include <random>
#include <string>

#include "common/schema.h"

namespace quadland::config {

// Each sample starts from `start` (the values a table does not draw, such as paths, stay).
template <class T>
void ExpectRoundTrip(const Schema<T>& schema, int samples, std::uint64_t seed = 1,
                     const T& start = T{}) {
  std::mt19937_64 engine(seed);
  const auto u = [&engine] { return static_cast<double>(engine() >> 11) * 0x1.0p-53; };
  for (int i = 0; i < samples; ++i) {
    T c = start;
    schema.Sample(u, &c);
    ASSERT_NO_THROW(schema.Validate(c)) << schema.name() << " sample " << i;
    const std::string text = EmitYaml(schema.Dump(c));
    Map m(ParseYaml(text, "dump.yaml"), "dump.yaml", "");
    T back;
    ASSERT_NO_THROW(back = schema.Parse(m)) << schema.name() << " sample " << i << ":\n" << text;
    EXPECT_TRUE(schema.Equal(back, c)) << schema.name() << " sample " << i << ":\n" << text;
    EXPECT_EQ(EmitYaml(schema.Dump(back)), text) << schema.name() << " sample " << i;
  }
}

}  // namespace quadland::config
