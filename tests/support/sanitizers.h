/// @file sanitizers.h
/// NYQVOL_HAS_FEATURE(address_sanitizer): whether this test is built with a sanitizer (clang's
/// __has_feature; GCC defines __SANITIZE_ADDRESS__ instead, which tests check beside it).
#pragma once

#if defined(__has_feature)
#define NYQVOL_HAS_FEATURE(x) __has_feature(x)
#else
#define NYQVOL_HAS_FEATURE(x) 0
#endif
