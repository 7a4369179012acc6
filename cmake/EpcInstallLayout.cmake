# Where an install puts what epc reads at run time, and how a binary finds it from its own path.
#
# share/epc (EPC_INSTALL_DATADIR) holds scenarios/, scripts/ and embedded/ in the source tree's
# layout, so the code that looks beside the scenario folder for scripts/ or embedded/ works in both.

set(EPC_INSTALL_DATADIR ${CMAKE_INSTALL_DATADIR}/epc)

# epc_relative_install_path(OUT FROM TO): the path from install folder FROM to install folder TO
# (each below the prefix, or absolute). A binary installed in FROM adds it to its own folder to
# find TO; with both below the prefix the prefix cancels out, so the installed tree can be moved.
function(epc_relative_install_path out from to)
  foreach(v from to)
    if(NOT IS_ABSOLUTE "${${v}}")
      set(${v} "${CMAKE_INSTALL_PREFIX}/${${v}}")
    endif()
  endforeach()
  file(RELATIVE_PATH rel "${from}" "${to}")
  set(${out} "${rel}" PARENT_SCOPE)
endfunction()
