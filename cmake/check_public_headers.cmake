# Fails if a public header (under ROOT = include/) includes anything but a
# public header ("slipbench/...") or a system header (<...>): an internal
# header of src/ may not be reached from the API, not even by a relative
# path. Writes STAMP on success. Run by the build (CMakeLists.txt).
file(GLOB_RECURSE headers ${ROOT}/slipbench/*.hpp)
set(bad "")
foreach(h ${headers})
  file(STRINGS ${h} lines REGEX "^[ \t]*#[ \t]*include")
  foreach(l ${lines})
    if(l MATCHES "^[ \t]*#[ \t]*include[ \t]*\"([^\"]*)\"")
      set(inc ${CMAKE_MATCH_1})
      if(NOT inc MATCHES "^slipbench/" OR inc MATCHES "\\.\\.")
        list(APPEND bad "${h}: ${l}")
      endif()
    elseif(l MATCHES "^[ \t]*#[ \t]*include[ \t]*<([^>]*)>")
      if(CMAKE_MATCH_1 MATCHES "\\.\\.|(^|/)src/")
        list(APPEND bad "${h}: ${l}")
      endif()
    else()
      list(APPEND bad "${h}: ${l} (not a plain include)")
    endif()
  endforeach()
endforeach()
if(bad)
  list(JOIN bad "\n  " msg)
  message(FATAL_ERROR "public headers must include only public (slipbench/...) or system "
                      "headers, never an internal one of src/:\n  ${msg}")
endif()
file(TOUCH ${STAMP})
