#pragma once
//! One description of the fields of a configuration struct: its name in files and in Python, the
//! member it is stored in, and the comment written beside it in a TOML file. The TOML reader and
//! writer (src/io: servo_file.cpp, plant_file.cpp) and the Python pickling (bindings/python) walk
//! the same list, so a new field of ServoConfig or PlantConfig is one line in servo_fields.hpp or
//! plant_fields.hpp. Header-only, no TOML library: the real-time headers do not depend on this one.

#include <array>
#include <cstddef>
#include <string_view>
#include <tuple>
#include <type_traits>
#include <utility>

namespace ddscara {

//! One field: key (also the Python attribute), member pointer, file comment ("" = none).
template <typename Struct, typename Member>
struct Field {
  std::string_view key;
  Member Struct::*member;
  std::string_view comment;
};

//! Field{key, &S::m, comment} with the types deduced.
template <typename Struct, typename Member>
constexpr Field<Struct, Member> field(std::string_view key, Member Struct::*member, std::string_view comment = {}) {
  return {key, member, comment};
}

//! Specialized per configuration struct with `static constexpr std::string_view name` (the type's
//! name in messages) and `static constexpr auto fields` (a std::tuple of Field, in declaration order).
template <typename T>
struct ConfigFields;

//! A struct described by ConfigFields.
template <typename T>
concept DescribedStruct = requires {
  ConfigFields<T>::name;
  ConfigFields<T>::fields;
};

//! Specialized per enum read from / written to files: `static constexpr std::array<std::pair<
//! std::string_view, E>, N> values` with the spellings of the files (the Python enum's names).
template <typename E>
struct EnumNames;

//! An enum described by EnumNames.
template <typename E>
concept NamedEnum = requires { EnumNames<E>::values; };

//! Calls f(field) for every field of T, in declaration order.
template <DescribedStruct T, typename F>
constexpr void for_each_field(F&& f) {
  std::apply([&](const auto&... fs) { (f(fs), ...); }, ConfigFields<T>::fields);
}

//! The member pointers of T's fields as a tuple (for the pickling helpers).
template <DescribedStruct T>
constexpr auto member_pointers() {
  return std::apply([](const auto&... fs) { return std::make_tuple(fs.member...); }, ConfigFields<T>::fields);
}

namespace detail {
//! Converts to anything: counts the members of an aggregate by how many it can be initialized from.
struct AnyInitializer {
  template <typename T>
  constexpr operator T() const;  // declared only: used in unevaluated contexts
};
template <typename T, std::size_t... I>
constexpr bool initializable_from(std::index_sequence<I...>) {
  return requires { T{(static_cast<void>(I), AnyInitializer{})...}; };
}
}  // namespace detail

//! Number of members of the aggregate T (the largest N such that T{x1, ..., xN} compiles; brace
//! elision does not apply because each x converts to the member itself). The field headers check
//! it against their lists, so a member added to a configuration struct without its Field line
//! stops the build at the list (static_assert "... has a member that is not in its field list").
template <typename T, std::size_t N = 0>
constexpr std::size_t aggregate_member_count() {
  if constexpr (N > 64) return N;  // not an aggregate of a countable size
  else if constexpr (detail::initializable_from<T>(std::make_index_sequence<N + 1>{}))
    return aggregate_member_count<T, N + 1>();
  else return N;
}

//! True when T's field list names as many members as T has.
template <DescribedStruct T>
constexpr bool field_list_is_complete() {
  return aggregate_member_count<T>() == std::tuple_size_v<std::remove_cvref_t<decltype(ConfigFields<T>::fields)>>;
}

//! The file spelling of an enum value ("" when the value has no name).
template <NamedEnum E>
constexpr std::string_view enum_name(E value) {
  for (const auto& [name, v] : EnumNames<E>::values)
    if (v == value) return name;
  return {};
}

}  // namespace ddscara
