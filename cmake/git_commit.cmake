# Run at every build (the target tumbler_git_commit): writes OUT, a header holding the
# commit the sources were built from, "-dirty" appended where tracked files differ from
# it (a patch being tried, an edit not committed yet), "unknown" outside a git checkout.
# configure_file leaves OUT untouched when the text is the same, so a build after no
# commit recompiles nothing. Read at configure time only, the stamp went stale: a rebuild
# after a commit kept recording the old one.
#   cmake -DGIT=... -DSOURCE=... -DOUT=... -P cmake/git_commit.cmake
set(commit "unknown")
if(GIT)
  execute_process(COMMAND ${GIT} rev-parse --short=12 HEAD WORKING_DIRECTORY ${SOURCE}
    OUTPUT_VARIABLE head OUTPUT_STRIP_TRAILING_WHITESPACE ERROR_QUIET RESULT_VARIABLE rc)
  if(rc EQUAL 0)
    set(commit ${head})
    execute_process(COMMAND ${GIT} status --porcelain --untracked-files=no WORKING_DIRECTORY ${SOURCE}
      OUTPUT_VARIABLE changes ERROR_QUIET RESULT_VARIABLE rc2)
    if(NOT rc2 EQUAL 0 OR NOT changes STREQUAL "")
      set(commit "${commit}-dirty")
    endif()
  endif()
endif()
file(CONFIGURE OUTPUT ${OUT} CONTENT "#pragma once
// Generated at build time by cmake/git_commit.cmake: the commit the sources were built from.
namespace engine {
inline constexpr const char* kGitCommit = \"${commit}\";
}  // namespace engine
" @ONLY)
