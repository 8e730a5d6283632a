#include <ddscara/ddscara.hpp>
#include <gtest/gtest.h>
TEST(Smoke, Builds) { ddscara::ScaraModel m(ddscara::paper_ddscara()); EXPECT_GT(m.a(), 0); }
